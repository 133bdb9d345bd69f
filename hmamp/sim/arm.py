"""``ArmEnv``: N Kinova Gen3 arms holding a tool, stepped together on CPU MuJoCo
(``EnvConfig.backend="cpu"``) or as the worlds of one MuJoCo Warp model (``"warp"``,
:mod:`hmamp.sim.warp_backend`). The arm and its tool only: no target, no reward, no end of an
episode; a task (:mod:`hmamp.tasks`) adds those on top.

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

import mujoco
import numpy as np

from hmamp.motion.features import HEAD
from hmamp.sim import gen3
from hmamp.sim.backend import MujocoBackend, PhysicsBackend
from hmamp.sim.env_config import EnvConfig, check_config, speed_limited
from hmamp.sim.observation import build_observation, obs_layout
from hmamp.sim.reference import at_velocity, scaled_into_limits, toward_target
from hmamp.sim.scene import KEYPOINT_SITES, scene_xml
from hmamp.sim.task_space import HeadJacobian, joint_velocities
from hmamp.sim.warp_backend import WarpBackend

REFERENCE_SPEED_FRACTION = 0.95  # the reference keeps 5 % below the limit: tracking overshoot room


def make_backend(cfg: EnvConfig, model) -> PhysicsBackend:
    """The physics ``cfg.backend`` names, for ``cfg.num_envs`` copies of ``model``."""
    if cfg.backend == "warp":
        return WarpBackend(model, cfg.num_envs)
    return MujocoBackend(model, cfg.num_envs, cfg.threads)


def sensor_slice(model, name: str) -> slice:
    """The columns of sensor ``name`` in ``sensordata``."""
    s = model.sensor(name)
    return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))


class ArmEnv:
    """Batched arms with a tool: the action mapping, the rate-limited reference, the servo, the
    physics and the arm's per-substep signals. Arrays are float32 numpy. A task subclasses it
    (:class:`hmamp.tasks.hammer.env.HammerEnv`) and adds its objects' resets, the end of an
    episode, the reward and the target the observation points at (:meth:`_target`)."""

    FRICTION_GEOMS = ("hammer_head",)  # geoms whose friction is randomised per episode; a task adds its own

    HOME_QPOS = gen3.HOME_QPOS  # rad: where episodes start, the null-space drift's rest and absolute actions' zero

    def __init__(self, cfg: EnvConfig | None = None, seed: int = 0, backend: PhysicsBackend | None = None) -> None:
        self.cfg = cfg = check_config(cfg or EnvConfig())
        self.nsub = int(round(cfg.control_dt / cfg.timestep))
        model = self.load_scene()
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
        self.default_qpos = np.asarray(self.HOME_QPOS, np.float32)
        self._home = np.asarray(self.HOME_QPOS, np.float64)

        self._q_lo, self._q_hi = gen3.POSITION_LOWER.copy(), gen3.POSITION_UPPER.copy()
        self._vmax = REFERENCE_SPEED_FRACTION * gen3.VELOCITY_LIMIT
        self._amax = gen3.ACCELERATION_LIMIT.copy()
        self.velocity_limit = gen3.VELOCITY_LIMIT.astype(np.float32)
        self._kp = (gen3.TRACKING_KP if cfg.gains == "tracking" else gen3.PAPER_KP).astype(np.float64)
        self._kd = (gen3.TRACKING_KD if cfg.gains == "tracking" else gen3.PAPER_KD).astype(np.float64)

        self._s_kp = [sensor_slice(model, s) for s in KEYPOINT_SITES]
        self._s_eex, self._s_eey = sensor_slice(model, "ee_x"), sensor_slice(model, "ee_y")
        self._s_tau = slice(sensor_slice(model, "tau_joint_1").start, sensor_slice(model, "tau_joint_7").stop)
        self._pd_ids = np.arange(7)
        self._friction_geoms = np.array([model.geom(g).id for g in self.FRICTION_GEOMS])

        self.rng = np.random.default_rng(seed)
        self._ctrl = np.zeros((n, model.nu))
        self._ctrl[:, 7:] = 1.0 if self.limited else 0.0  # brake + governor switch
        self._q_ref = np.tile(self._home, (n, 1))
        self._v_ref = np.zeros((n, 7))
        self._prev_action = np.zeros((n, self.action_dim), np.float32)
        self._step = np.zeros(n, np.int64)
        # info["signals"]: the per-step physics figures evaluation's metrics read; the learner
        # never reads them and turns them off (Python work between two physics calls)
        self.signals = True

    @staticmethod
    def load_scene() -> mujoco.MjModel:
        """The compiled scene: the arm alone here; a task's, with its objects, in a task."""
        return mujoco.MjModel.from_xml_string(scene_xml())

    # -- reset ------------------------------------------------------------------------------
    def _randomize_dynamics(self, ids: np.ndarray) -> None:
        """Draw envs ``ids``' tool friction and PD gain scale for their new episode (``cfg.randomize``)."""
        cfg, k = self.cfg, len(ids)
        if cfg.randomize:
            friction = self.rng.uniform(*cfg.friction_range, (k, len(self._friction_geoms)))
            scale = self.rng.uniform(*cfg.gain_scale_range, (k, 7))
        else:
            friction = np.ones((k, len(self._friction_geoms)))
            scale = np.ones((k, 7))
        kp, kd = self._kp * scale, self._kd * scale
        bias = np.stack([np.zeros_like(kp), -kp, -kd], axis=-1)
        self.backend.set_actuator_params(ids, self._pd_ids, kp, bias)
        self.backend.set_geom_friction(ids, self._friction_geoms, friction)

    def _set_arm_state(self, ids: np.ndarray, qpos: np.ndarray, qd: np.ndarray) -> None:
        """Put envs ``ids``' arms at joint angles ``qpos (k, 7)`` rad moving at ``qd (k, 7)`` rad/s,
        the reference with them, at episode step 0; the rest of the state (a task's objects) at rest."""
        k = len(ids)
        qvel = np.zeros((k, self.backend.nv))
        qvel[:, :7] = qd
        self.backend.set_state(ids, np.column_stack([qpos, np.zeros((k, self.backend.nq - 7))]), qvel, qpos)
        self.backend.forward(ids)
        self._q_ref[ids] = qpos
        self._v_ref[ids] = qd
        self._prev_action[ids] = 0.0
        self._step[ids] = 0

    def _within_speed_limits(self, qd: np.ndarray) -> np.ndarray:
        """Joint velocities ``qd (k, 7)`` rad/s scaled down, each row as a whole, to the speed limits."""
        return scaled_into_limits(qd, self._vmax) if self.limited else qd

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

    def _drive(self, a: np.ndarray) -> None:
        """Turn the actions ``a`` into this control step's reference and servo set point."""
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
        self._prev_action[:] = a

    def _physics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One control step of physics: ``(sensors (N, nsub, S), qvel (N, nsub, nv), diverged (N,))``."""
        sens, qvel, diverged = self.backend.step(self._ctrl, self.nsub)
        return sens, qvel, diverged | ~np.isfinite(sens).all(axis=(1, 2))

    def _arm_signals(self, sens: np.ndarray, qvel: np.ndarray) -> dict[str, np.ndarray]:
        """The arm's figures of the step just taken (float64): ``keypoints (N, 7, 3)`` m at its
        end, ``head_sub (N, nsub, 3)`` m the head at every substep; with :attr:`signals` also
        ``torque (N, nsub, 7)`` N*m, ``power (N, nsub, 7)`` W per joint and substep, ``energy`` J of
        |power|, ``peak_qvel (N, 7)`` rad/s."""
        last = sens[:, -1]
        out = {"keypoints": np.stack([last[:, s] for s in self._s_kp], axis=1),
               "head_sub": sens[:, :, self._s_kp[HEAD]]}
        if not self.signals:
            return out
        tau = sens[:, :, self._s_tau]
        power = tau * qvel[:, :, :7]
        return out | {
            "torque": tau,
            "power": power,
            "energy": np.abs(power).sum(axis=(1, 2)) * self.backend.timestep,
            "peak_qvel": np.abs(qvel[:, :, :7]).max(axis=1),
        }

    # -- observations --------------------------------------------------------------------
    @property
    def episode_step(self) -> np.ndarray:
        """Control steps taken in each env's current episode (N,), int (0 right after a reset)."""
        return self._step.copy()

    def keypoints(self) -> np.ndarray:
        """Current robot keypoints (N, 7, 3) in :data:`hmamp.motion.features.FEATURE_ROLES` order."""
        s = self.backend.sensordata
        return np.stack([s[:, sl] for sl in self._s_kp], axis=1).astype(np.float32)

    def _target(self) -> np.ndarray:
        """The point the task aims the tool at, (N, 3) m float64 (the observation's ``nail_pos``)."""
        raise NotImplementedError

    def _observe(self) -> np.ndarray:
        cfg, be, n = self.cfg, self.backend, self.num_envs
        s = be.sensordata
        head = s[:, self._s_kp[HEAD]].copy()
        target = self._target().copy()
        q = be.qpos[:, :7] - self._home
        if cfg.obs_noise:
            head += self.rng.uniform(-cfg.noise_pos, cfg.noise_pos, (n, 3))
            target += self.rng.uniform(-cfg.noise_pos, cfg.noise_pos, (n, 3))
            q = q + self.rng.uniform(-cfg.noise_joint, cfg.noise_joint, (n, 7))
        return build_observation(head, target, q, be.qvel[:, :7], s[:, self._s_eex], s[:, self._s_eey],
                                 self._prev_action, self._step / cfg.episode_steps)

    def close(self) -> None:
        close = getattr(self.backend, "close", None)
        if close:
            close()
