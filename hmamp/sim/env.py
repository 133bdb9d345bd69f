"""``HammerEnv``: N Kinova Gen3 arms with a hammer, one nail each, stepped together on CPU MuJoCo
(``EnvConfig.backend="cpu"``) or as the worlds of one MuJoCo Warp model (``"warp"``,
:mod:`hmamp.sim.warp_backend`).

Control (SPEC 5): the policy's action ``a`` (N, 7) gives joint targets
``q_des = default + 0.5 * a`` (clipped to the joint ranges); with ``action_mode="cartesian"`` ``a`` (N, 6) is the head's twist, which moves the reference at the
joint velocities of :mod:`hmamp.sim.task_space`. A joint PD servo in MuJoCo
(``kp*(q_ref - q) - kd*qd``, gravity compensation added, total clamped to 39/9 N*m, the unlimited
arm's 100/80/70/20) runs at every 0.002 s substep; the policy acts at 50 Hz (10 substeps).

Speed limits (``arm="gen3"``, the default; ``arm="unlimited"`` gives the authors' simulated arm,
no speed limits and torques up to their gears, where in absolute mode ``q_ref = q_des`` jumps
at every control step and in cartesian mode ``q_ref`` moves at the commanded joint velocities):

1. A rate-limited reference. Per control step ``q_ref`` moves toward ``q_des`` with a velocity
   ``|v| <= vmax`` (1.3963 rad/s joints 1-4, 1.2218 rad/s 5-7) and an acceleration
   ``|dv/dt| <= 8.6 rad/s^2`` (Kinova's figures), slowing down in time to stop at the target.
   The servo's set point integrates this velocity inside MuJoCo, so it moves smoothly through
   the substeps instead of jumping every 20 ms. A well-damped servo following such a reference
   stays near the limit on its own, but not under every disturbance: an impact, gravity or
   a whipping neighbour joint can still push a joint faster.
   The reference keeps 5 % below the limit (room for tracking overshoot) and the servo gets
   velocity feedforward, ``kp*(q_ref - q) + kd*(v_ref - qd)`` (the set point leads by
   ``kd/kp*v_ref``), so it follows the reference closely.
2. A speed governor on the motor: a damper ``-c*(qd - vmax)`` acting only beyond the limit
   (c = 800 N*m*s/rad joints 1-4, 200 wrist), built from two MuJoCo actuators and part of the
   motor torque (the joint's 39/9 N*m clamp covers it, like a real drive's speed loop, which
   brakes with the motor it has). It costs nothing in Python. We chose it over a high
   constant joint damping (which would slow every motion) and over a Python torque-speed clamp
   per substep (~5x slower). Larger c chatters: inside the joint clamp MuJoCo's implicit
   integration does not see the saturation.

Measured limits of this honest-torque design: under random and bang-bang actions the joints stay
within 5 % of their limits except where a motor is overpowered (e.g. the 9 N*m wrist when the
big joints saturate at 39 N*m and whip it); there no torque within the limits can hold the speed
(worst seen: joint 6 at 1.45x in 32 envs x 300 bang-bang steps). Collisions that end an
episode (robot-table) can spike speeds ~2x in their last step.

Per step the physics runs in C (``mujoco.rollout``, one call for all envs and substeps);
force, impulse, energy and peak speeds are accumulated over the substeps from the sensors.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hmamp.errors import UserError
from hmamp.motion.features import FEATURE_ROLES, HEAD
from hmamp.sim import gen3
from hmamp.sim.env_config import EnvConfig, check_config, speed_limited
from hmamp.sim.backend import MujocoBackend, PhysicsBackend
from hmamp.sim.blows import BLOW_WINDOW, CONTACT_FORCE, Blows  # noqa: F401  (re-exported)
from hmamp.sim.reference import at_velocity, scaled_into_limits, toward_target
from hmamp.sim.observation import OBS_LAYOUT, build_observation, obs_layout  # noqa: F401 (OBS_LAYOUT re-exported)
from hmamp.sim.scene import BLOCK_HALF, KEYPOINT_SITES, NAIL_PROTRUSION, TABLE_Z, load_model
from hmamp.sim.task_space import HeadJacobian, joint_velocities
from hmamp.sim.warp_backend import WarpBackend

NAIL_HEAD_Z = TABLE_Z + 2 * BLOCK_HALF[2] + NAIL_PROTRUSION  # nail head height at depth 0, m

REFERENCE_SPEED_FRACTION = 0.95  # the reference keeps 5 % below the limit: tracking overshoot room
FAILURE_CONTACTS = ("self", "table", "block")  # the arm on its base; arm or hammer on the table; on the nail block
KEYPOINT_ROLES = FEATURE_ROLES  # the keypoint sites, in the order the features read them


def make_backend(cfg: EnvConfig, model) -> PhysicsBackend:
    """The physics ``cfg.backend`` names, for ``cfg.num_envs`` copies of ``model``."""
    if cfg.backend == "warp":
        return WarpBackend(model, cfg.num_envs)
    return MujocoBackend(model, cfg.num_envs, cfg.threads)


class HammerEnv:
    """Batched hammering environments with per-env auto-reset. Arrays are float32 numpy."""

    def __init__(self, cfg: EnvConfig | None = None, seed: int = 0, backend: PhysicsBackend | None = None) -> None:
        self.cfg = cfg = check_config(cfg or EnvConfig())
        nsub = cfg.control_dt / cfg.timestep
        self.nsub = int(round(nsub))
        model = load_model()
        model.opt.timestep = cfg.timestep
        self.limited = speed_limited(cfg)
        if not self.limited:
            torque = np.column_stack([-gen3.UNLIMITED_TORQUE, gen3.UNLIMITED_TORQUE])
            model.jnt_actfrcrange[:7] = torque
            model.actuator_forcerange[:7] = torque
        self.model = model
        self.num_envs = n = cfg.num_envs
        self.backend = backend or make_backend(cfg, model)
        self.action_dim = 6 if cfg.action_mode == "cartesian" else 7
        self.obs_layout = obs_layout(self.action_dim)
        self.obs_dim = sum(s for _, s in self.obs_layout)
        self._head_jacobian = HeadJacobian(model) if cfg.action_mode == "cartesian" else None
        self.default_qpos = gen3.HOME_QPOS.astype(np.float32)
        self._home = gen3.HOME_QPOS.astype(np.float64)

        self._q_lo, self._q_hi = gen3.POSITION_LOWER.copy(), gen3.POSITION_UPPER.copy()
        self._vmax = REFERENCE_SPEED_FRACTION * gen3.VELOCITY_LIMIT
        self._amax = gen3.ACCELERATION_LIMIT.copy()
        self.velocity_limit = gen3.VELOCITY_LIMIT.astype(np.float32)
        self._kp = (gen3.TRACKING_KP if cfg.gains == "tracking" else gen3.PAPER_KP).astype(np.float64)
        self._kd = (gen3.TRACKING_KD if cfg.gains == "tracking" else gen3.PAPER_KD).astype(np.float64)

        # sensor addresses
        def adr(name: str) -> slice:
            s = model.sensor(name)
            return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

        self._s_kp = [adr(s) for s in KEYPOINT_SITES]
        self._s_eex, self._s_eey = adr("ee_x"), adr("ee_y")
        self._s_nail, self._s_depth = adr("nail_head"), adr("nail_depth")
        hn = adr("head_nail")
        self._s_force = slice(hn.start + 1, hn.stop)
        self._s_fail = [adr("self_contact").start, adr("world_contact").start, adr("block_contact").start]
        self._s_tau = slice(adr("tau_joint_1").start, adr("tau_joint_7").stop)
        self._pd_ids = np.arange(7)
        self._friction_geoms = np.array([model.geom("hammer_head").id, model.geom("nail").id])

        self.rng = np.random.default_rng(seed)
        self._ctrl = np.zeros((n, model.nu))
        self._ctrl[:, 7:] = 1.0 if self.limited else 0.0  # brake + governor switch
        self._q_ref = np.tile(self._home, (n, 1))
        self._v_ref = np.zeros((n, 7))
        self._prev_action = np.zeros((n, self.action_dim), np.float32)
        self._step = np.zeros(n, np.int64)
        self.blows = Blows(n, self.velocity_limit, cfg.knock_force, cfg.clear_height, self.backend.timestep)
        self._return = np.zeros(n)
        self._nail_xy = np.zeros((n, 2))
        self.start_poses = None  # a hmamp.sim.start_poses.StartPoses, see set_start_poses
        self.reset()

    # -- reset ------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, nail_xy: np.ndarray | None = None) -> np.ndarray:
        """Reset all envs; ``nail_xy`` (N, 2) fixes the nail positions (else uniform in the region)."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        if nail_xy is not None:
            nail_xy = np.asarray(nail_xy, np.float64)
            if nail_xy.shape != (self.num_envs, 2) or not np.isfinite(nail_xy).all():
                raise UserError(f"nail_xy must be a finite ({self.num_envs}, 2) array, got shape {nail_xy.shape}", "reset(nail_xy)")
        self._reset_envs(np.arange(self.num_envs), nail_xy)
        return self._observe()

    def _reset_envs(self, ids: np.ndarray, nail_xy: np.ndarray | None = None) -> None:
        cfg, k = self.cfg, len(ids)
        if k == 0:
            return
        if nail_xy is None:
            nail_xy = np.stack([self.rng.uniform(*cfg.nail_x, k), self.rng.uniform(*cfg.nail_y, k)], axis=1)
        self._nail_xy[ids] = nail_xy
        self.backend.set_body_pos(ids, "nail_block", np.column_stack([nail_xy, np.full(k, TABLE_Z)]))
        if cfg.randomize:
            friction = self.rng.uniform(*cfg.friction_range, (k, 2))
            scale = self.rng.uniform(*cfg.gain_scale_range, (k, 7))
        else:
            friction = np.ones((k, 2))
            scale = np.ones((k, 7))
        kp, kd = self._kp * scale, self._kd * scale
        bias = np.stack([np.zeros_like(kp), -kp, -kd], axis=-1)
        self.backend.set_actuator_params(ids, self._pd_ids, kp, bias)
        self.backend.set_geom_friction(ids, self._friction_geoms, friction)
        home = np.tile(self._home, (k, 1))
        qd = np.zeros((k, 7))
        if cfg.start_pose_fraction > 0 and self.start_poses is not None:
            ref = self.rng.random(k) < cfg.start_pose_fraction
            if ref.any():
                home[ref], v = self.start_poses.sample(nail_xy[ref], self.rng)
                if cfg.start_pose_velocity:
                    qd[ref] = self._within_speed_limits(v)
        qvel = np.zeros((k, self.backend.nv))
        qvel[:, :7] = qd
        self.backend.set_state(ids, np.column_stack([home, np.zeros(k)]), qvel, home)
        self.backend.forward(ids)
        self.blows.reset(ids, self.backend.sensordata[ids][:, self._s_kp[HEAD]], qd)
        self._q_ref[ids] = home
        self._v_ref[ids] = qd
        self._prev_action[ids] = 0.0
        self._step[ids] = 0
        self._return[ids] = 0.0

    def _within_speed_limits(self, qd: np.ndarray) -> np.ndarray:
        """Joint velocities ``qd (k, 7)`` rad/s scaled down, each row as a whole, to the speed limits."""
        return scaled_into_limits(qd, self._vmax) if self.limited else qd

    def set_start_poses(self, start_poses) -> None:
        """Use ``start_poses`` (:class:`hmamp.sim.start_poses.StartPoses`) for the fraction
        ``cfg.start_pose_fraction`` of the episodes that start from now on."""
        self.start_poses = start_poses

    # -- step -------------------------------------------------------------------------------
    def _check_actions(self, actions: Any) -> np.ndarray:
        if hasattr(actions, "detach"):  # torch tensor
            actions = actions.detach().cpu().numpy()
        a = np.asarray(actions, dtype=np.float32)
        if a.shape != (self.num_envs, self.action_dim):
            raise ValueError(f"actions must have shape ({self.num_envs}, {self.action_dim}), got {a.shape}")
        if not np.isfinite(a).all():
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
            raise ValueError(f"actions contain NaN or inf (envs {bad[:8].tolist()})")
        return a

    def _reference(self, q_des: np.ndarray) -> None:
        """Move q_ref toward q_des within the speed and acceleration limits (one control step)."""
        dt = self.cfg.control_dt
        if not self.limited:
            self._v_ref[:] = (q_des - self._q_ref) / dt
            self._q_ref[:] = q_des
            return
        self._q_ref[:], self._v_ref[:] = toward_target(q_des, self._q_ref, self._v_ref, self._vmax, self._amax, dt)

    def _reference_velocity(self, qd: np.ndarray) -> None:
        """Move q_ref at joint velocities ``qd`` (N, 7) rad/s for one control step
        (:func:`hmamp.sim.reference.at_velocity`)."""
        self._q_ref[:], self._v_ref[:] = at_velocity(qd, self._q_ref, self._v_ref, self._vmax, self._amax,
                                                     self.cfg.control_dt, self._q_lo, self._q_hi, self.limited)

    def actions_for(self, q_target: np.ndarray) -> np.ndarray:
        """The actions (N, 7) whose joint targets are ``q_target`` (N, 7) rad this step: the
        inverse of the action mapping (``cfg.action_mode``), for planners that drive the env."""
        q_target = np.asarray(q_target, np.float64)
        if self.cfg.action_mode == "cartesian":
            raise ValueError("joint targets have no cartesian action: use action_mode 'absolute'")
        return ((q_target - self._home) / self.cfg.action_scale).astype(np.float32)

    def step(self, actions: Any):
        a = self._check_actions(actions)
        cfg, be, n = self.cfg, self.backend, self.num_envs
        a_clip = np.clip(a, -cfg.action_clip, cfg.action_clip).astype(np.float64)
        if cfg.action_mode == "cartesian":
            twist = np.concatenate([cfg.head_speed * a_clip[:, :3], cfg.turn_rate * a_clip[:, 3:]], axis=1)
            qd = joint_velocities(self._head_jacobian(self._q_ref), twist, self._q_ref, self._home, cfg.null_gain)
            self._reference_velocity(qd)
        else:
            q_des = self._home + cfg.action_scale * a_clip
            self._reference(np.clip(q_des, self._q_lo, self._q_hi))
        if self.limited or cfg.action_mode == "cartesian":
            # The servo set point integrates v_ref in MuJoCo; leading it by kd/kp*v_ref makes the
            # PD kp*(q_ref - q) + kd*(v_ref - qd): velocity feedforward without a second actuator.
            lead = (self._kd / self._kp) * self._v_ref
            be.set_act(np.arange(n), np.clip(self._q_ref - self._v_ref * self.cfg.control_dt + lead, self._q_lo, self._q_hi))
            self._ctrl[:, :7] = self._v_ref
        else:
            be.set_act(np.arange(n), self._q_ref)
            self._ctrl[:, :7] = 0.0

        sens, qvel, diverged = be.step(self._ctrl, self.nsub)
        dt = be.timestep
        force = sens[:, :, self._s_force]  # (N, nsub, 3): head on nail, world frame
        fmag = np.linalg.norm(force, axis=-1)
        peak_force = fmag.max(axis=1)
        impulse = force.sum(axis=1) * dt
        tau = sens[:, :, self._s_tau]
        power = tau * qvel[:, :, :7]  # W per joint and substep
        energy = np.abs(power).sum(axis=(1, 2)) * dt
        peak_qvel = np.abs(qvel[:, :, :7]).max(axis=1)
        contacts = (sens[:, :, self._s_fail] > 0).any(axis=1)  # (N, 3) in FAILURE_CONTACTS order
        failed_contact = contacts.any(axis=1)
        last = sens[:, -1]
        keypoints = np.stack([last[:, s] for s in self._s_kp], axis=1)
        head = keypoints[:, HEAD]
        nail = last[:, self._s_nail]

        diverged |= ~np.isfinite(sens).all(axis=(1, 2))
        failure = failed_contact & ~diverged
        head_sub = sens[:, :, self._s_kp[HEAD]]  # (N, nsub, 3) the head at every substep
        blow = self.blows.step(force, fmag, head, nail, failure | diverged, head_sub)
        early = blow["knock"] & (self._step < cfg.strike_after_steps)  # before the beat: a failure
        failure |= early
        knock = blow["knock"] & ~early
        self._step += 1
        timeout = self._step >= cfg.episode_steps
        blows_done = blow["over"] & (self.blows.count >= cfg.max_blows) if cfg.max_blows > 0 else np.zeros(n, bool)
        terminated = blows_done | failure
        truncated = (timeout | diverged) & ~terminated
        done = terminated | truncated
        # a knock before anything failed: a contact in the blow's trailing step does not undo it
        success = done & (self.blows.count > 0) & ~diverged & ~early

        dist = np.linalg.norm(head - nail, axis=1)
        off_axis = np.linalg.norm((head - nail)[:, :2], axis=1)
        budget = self.knock_budget(self._step - 1)
        rest = self.rest_of_episode(self._step) * (blows_done & ~failure)
        terms = {
            # paid once per blow, in the step its force first passes knock_force
            "force": cfg.w_force * np.minimum(peak_force / cfg.force_scale, 1.0) * budget * knock,
            "distance": cfg.w_distance * (1.0 - np.tanh(dist)) * (1.0 + rest),
            "aim": cfg.w_aim * (1.0 - np.tanh(off_axis / cfg.aim_scale)) * (1.0 + rest),
        }
        reward = sum(terms.values())
        reward = np.where(diverged, 0.0, reward)
        for k in terms:
            terms[k] = np.where(diverged, 0.0, terms[k]).astype(np.float32)
        self._return += reward
        self._prev_action[:] = a

        impact_speed, impact_qvel = self.blows.impact(fmag, head_sub, qvel[:, :, :7])
        info: dict[str, Any] = {
            "reward_terms": terms,
            "knock": knock,  # a blow's force first passed knock_force in this step (it pays)
            "blows": self.blows.count.copy(),  # blows counted in the episode so far
            "knock_budget": budget,  # what a knock in this step is worth, relative to one at step 0
            "rest": rest,  # discounted steps that an episode ended by its blows in this step forgoes
            "success": success,
            "failure": failure,
            # which contact ended a failed episode (several can in one step)
            "failure_contacts": {k: contacts[:, i] & failure for i, k in enumerate(FAILURE_CONTACTS)},
            "keypoints": keypoints.astype(np.float32),
            "target": nail.astype(np.float32),
            "signals": {
                "impulse": impulse.astype(np.float32),  # N*s, every head-nail contact of the step
                "blow_impulse": blow["impulse"].astype(np.float32),  # N*s, the blow's contact only
                # its two phases (hmamp.sim.blows): the first force pulse, then the arm pressing
                "impact_impulse": blow["impact_impulse"].astype(np.float32),  # N*s
                "pressing_impulse": blow["pressing_impulse"].astype(np.float32),  # N*s
                "impact_time": blow["impact_time"].astype(np.float32),  # s of the impact phase in this step
                "contact_time": blow["contact_time"].astype(np.float32),  # s of the blow's contact in this step
                "peak_force": peak_force.astype(np.float32),
                "force_trace": fmag.astype(np.float32),  # (N, nsub) |F| at every physics substep, N
                "energy": energy.astype(np.float32),
                # sum_i integral tau_i omega_i dt: the work the arm gets back while lowering counts against it
                "energy_signed": (power.sum(axis=(1, 2)) * dt).astype(np.float32),
                # sum_i integral max(tau_i omega_i, 0) dt, J: what motors without regeneration draw
                "energy_positive": (np.maximum(power, 0.0).sum(axis=(1, 2)) * dt).astype(np.float32),
                "impact_speed": impact_speed.astype(np.float32),  # m/s, head speed as it first touched the nail
                "impact_qvel_fraction": impact_qvel.astype(np.float32),  # |qd_i| / limit_i at that instant
                "torque": tau.mean(axis=1).astype(np.float32),
                "qvel": qvel[:, -1, :7].astype(np.float32),
                "qpos": be.qpos[:, :7].astype(np.float32),  # rad, at the step's end
                "peak_qvel": peak_qvel.astype(np.float32),
                "head_pos": head.astype(np.float32),
                "nail_depth": last[:, self._s_depth.start].astype(np.float32),
            },
            "diverged": int(diverged.sum()),
        }
        ids = np.flatnonzero(done)
        if len(ids):
            info["episode"] = {
                "env_ids": ids,
                "return": self._return[ids].astype(np.float32),
                "length": self._step[ids].copy(),
                "success": success[ids],
                "failure": failure[ids],
                "diverged": diverged[ids],
            }
            self._reset_envs(ids)
        obs = self._observe()
        return obs, reward.astype(np.float32), terminated, truncated, info

    def rest_of_episode(self, step: np.ndarray) -> np.ndarray:
        """``sum_{k=1}^{L - step} reward_gamma**k``: the discounted steps an episode that ends after
        ``step`` control steps (of its limit L) forgoes. An episode ended by its blows is paid its
        last step's distance term for them, as if the head stayed on the nail: a knock must not
        cost the per-step rewards it ends (AMP's strike task pays the hit for the whole episode)."""
        g, left = self.cfg.reward_gamma, np.maximum(self.cfg.episode_steps - np.asarray(step), 0)
        return g * (1.0 - g**left) / (1.0 - g) if g < 1.0 else left.astype(np.float64)

    def knock_budget(self, step: np.ndarray) -> np.ndarray:
        """The strike time budget's factor ``reward_gamma**-min(step, force_budget_steps)`` for a
        knock at episode ``step`` (0-based): 1 without a budget."""
        return self.cfg.reward_gamma ** -np.minimum(np.asarray(step), self.cfg.force_budget_steps)

    # -- observations --------------------------------------------------------------------
    @property
    def episode_step(self) -> np.ndarray:
        """Control steps taken in each env's current episode (N,), int (0 right after a reset)."""
        return self._step.copy()

    def keypoints(self) -> np.ndarray:
        """Current robot keypoints (N, 7, 3) in KEYPOINT_ROLES order."""
        s = self.backend.sensordata
        return np.stack([s[:, sl] for sl in self._s_kp], axis=1).astype(np.float32)

    def targets(self) -> np.ndarray:
        """Current nail head positions (N, 3)."""
        return self.backend.sensordata[:, self._s_nail].astype(np.float32)

    def _observe(self) -> np.ndarray:
        cfg, be, n = self.cfg, self.backend, self.num_envs
        s = be.sensordata
        head = s[:, self._s_kp[HEAD]].copy()
        nail = s[:, self._s_nail].copy()
        q = be.qpos[:, :7] - self._home
        if cfg.obs_noise:
            head += self.rng.uniform(-cfg.noise_pos, cfg.noise_pos, (n, 3))
            nail += self.rng.uniform(-cfg.noise_pos, cfg.noise_pos, (n, 3))
            q = q + self.rng.uniform(-cfg.noise_joint, cfg.noise_joint, (n, 7))
        return build_observation(head, nail, q, be.qvel[:, :7], s[:, self._s_eex], s[:, self._s_eey],
                                 self._prev_action, self._step / cfg.episode_steps)

    def close(self) -> None:
        close = getattr(self.backend, "close", None)
        if close:
            close()

