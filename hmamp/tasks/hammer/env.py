"""``HammerEnv``: the hammer task on :class:`hmamp.sim.arm.ArmEnv`: one nail in a wooden block per
env, placed at random in the nail region; the blows the head deals it (:mod:`.blows`); the end of an
episode (its blows, a failure contact, a knock before the beat, the time limit); the reward
(:mod:`.rewards`) and the signals the metrics read. Units SI; arrays float32 numpy.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hmamp.errors import UserError
from hmamp.motion.features import HEAD
from hmamp.sim.arm import ArmEnv, sensor_slice
from hmamp.sim.env_config import EnvConfig
from hmamp.sim.backend import PhysicsBackend
from hmamp.sim.scene import TABLE_Z
from hmamp.tasks.hammer import rewards
from hmamp.tasks.hammer.blows import Blows
from hmamp.tasks.hammer.scene import NAIL_HEAD_Z, load_model
from hmamp.tasks.hammer.start_poses import NUM_RADII, motion_start_poses

FAILURE_CONTACTS = ("self", "table", "block")  # the arm on its base; arm or hammer on the table; on the nail block
CONTACT_SENSORS = ("self", "world", "block")  # the scene's ``<name>_contact`` sensors of those


class HammerEnv(ArmEnv):
    """Batched hammering environments with per-env auto-reset."""

    FRICTION_GEOMS = ("hammer_head", "nail")
    FAILURE_CONTACTS, CONTACT_SENSORS = FAILURE_CONTACTS, CONTACT_SENSORS
    target_axis = np.array([0.0, 0.0, 1.0])  # the nail's outward axis (world): the strike frame's z
    rewards = rewards  # the task's reward and style payout rule, for the learner

    @staticmethod
    def load_scene():
        return load_model()

    def __init__(self, cfg: EnvConfig | None = None, seed: int = 0, backend: PhysicsBackend | None = None) -> None:
        super().__init__(cfg, seed, backend)
        model, n = self.model, self.num_envs
        self._s_nail, self._s_depth = sensor_slice(model, "nail_head"), sensor_slice(model, "nail_depth")
        hn = sensor_slice(model, "head_nail")
        self._s_force = slice(hn.start + 1, hn.stop)
        self._s_fail = [sensor_slice(model, f"{s}_contact").start for s in self.CONTACT_SENSORS]
        self.blows = Blows(n, self.velocity_limit, self.cfg.knock_force, self.cfg.clear_height, self.backend.timestep,
                           self.target_axis)
        self._return = np.zeros(n)
        self.start_poses = None  # a hmamp.tasks.hammer.start_poses.StartPoses, see set_start_poses
        self.reset()

    # -- reset ------------------------------------------------------------------------------
    PLACEMENT = ("nail_x", "nail_y")  # what a placement's two numbers are: the nail's place on the table, m

    @classmethod
    def placements(cls, cfg: EnvConfig, n: int, seed: int) -> np.ndarray:
        """``(n, 2)`` placements (:data:`PLACEMENT`), uniform over the nail region, from ``seed`` only."""
        rng = np.random.default_rng([seed, 0x4E41494C])  # a stream of its own: "NAIL"
        return np.stack([rng.uniform(*cfg.nail_x, n), rng.uniform(*cfg.nail_y, n)], axis=1)

    def reset(self, seed: int | None = None, placement: np.ndarray | None = None) -> np.ndarray:
        """Reset all envs; ``placement`` (N, 2) fixes the nails (:data:`PLACEMENT`; else at random)."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        if placement is not None:
            placement = np.asarray(placement, np.float64)
            if placement.shape != (self.num_envs, 2) or not np.isfinite(placement).all():
                raise UserError(f"placement must be a finite ({self.num_envs}, 2) array, got shape {placement.shape}",
                                "reset(placement)")
        self._reset_envs(np.arange(self.num_envs), placement)
        return self._observe()

    def _draw_placements(self, k: int) -> np.ndarray:
        """``k`` random placements (:data:`PLACEMENT`) for episodes that start."""
        return np.stack([self.rng.uniform(*self.cfg.nail_x, k), self.rng.uniform(*self.cfg.nail_y, k)], axis=1)

    def _place(self, ids: np.ndarray, placement: np.ndarray) -> None:
        """Put the nails of envs ``ids`` at ``placement`` (k, 2): the block's mocap body on the table."""
        self.backend.set_body_pos(ids, "nail_block", np.column_stack([placement, np.full(len(ids), TABLE_Z)]))

    def _reset_envs(self, ids: np.ndarray, placement: np.ndarray | None = None) -> None:
        cfg, k = self.cfg, len(ids)
        if k == 0:
            return
        if placement is None:
            placement = self._draw_placements(k)
        self._place(ids, placement)
        self._randomize_dynamics(ids)
        pose, qd = np.tile(self._home, (k, 1)), np.zeros((k, 7))
        if cfg.start_pose_fraction > 0 and self.start_poses is not None:
            ref = self.rng.random(k) < cfg.start_pose_fraction
            if ref.any():
                pose[ref], v = self.start_poses.sample(*self._start_pose_keys(placement[ref]), self.rng)
                if cfg.start_pose_velocity:
                    qd[ref] = self._within_speed_limits(v)
        self._set_arm_state(ids, pose, qd)
        self.blows.reset(ids, self.backend.sensordata[ids][:, self._s_kp[HEAD]], qd)
        self._return[ids] = 0.0

    def use_reference_starts(self, clips: list, time_scale: float) -> None:
        """Reference starts from ``clips`` played ``time_scale`` x slower (:func:`.start_poses.motion_start_poses`)
        for nails across the region, at distances from the base on +x (joint 1 turns them toward a nail)."""
        x_lo, x_hi = self.cfg.nail_x
        y_far = max(abs(self.cfg.nail_y[0]), abs(self.cfg.nail_y[1]))
        y_near = 0.0 if self.cfg.nail_y[0] <= 0.0 <= self.cfg.nail_y[1] else min(map(abs, self.cfg.nail_y))
        radii = np.linspace(np.hypot(x_lo, y_near), np.hypot(x_hi, y_far), NUM_RADII)
        nails = np.column_stack([radii, np.zeros_like(radii), np.full_like(radii, NAIL_HEAD_Z)])
        self.set_start_poses(motion_start_poses(self.model, self.cfg, clips, time_scale, radii, nails))

    def _start_pose_keys(self, placement: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A start-pose table's row key (the nail's distance from the base, m) and the turn of
        joint 1 toward the nail (rad) for placements (k, 2)."""
        return np.hypot(placement[:, 0], placement[:, 1]), np.arctan2(placement[:, 1], placement[:, 0])

    def set_start_poses(self, start_poses) -> None:
        """Use ``start_poses`` (:class:`hmamp.tasks.hammer.start_poses.StartPoses`) for the fraction
        ``cfg.start_pose_fraction`` of the episodes that start from now on."""
        self.start_poses = start_poses

    # -- step -------------------------------------------------------------------------------
    def step(self, actions: Any):
        self._drive(self._check_actions(actions))
        sens, qvel, diverged = self._physics()
        arm = self._arm_signals(sens, qvel)
        force = sens[:, :, self._s_force]  # (N, nsub, 3): head on nail, world frame
        fmag = np.linalg.norm(force, axis=-1)
        last = sens[:, -1]
        head, nail = arm["keypoints"][:, HEAD], last[:, self._s_nail]
        ends = self._blows_and_ends(force, fmag, head, nail, sens, arm["head_sub"], diverged)
        peak_force = fmag.max(axis=1)
        terms, reward, budget, rest = rewards.goal_terms(
            self.cfg, self._step, peak_force, ends["knock"], ends["blows_done"] & ~ends["failure"], head, nail, diverged,
            self.target_axis)
        self._return += reward
        info = self._info(ends, terms, budget, rest, arm, force, fmag, qvel, nail, last, diverged)
        ids = np.flatnonzero(ends["done"])
        if len(ids):
            info["episode"] = {
                "env_ids": ids,
                "return": self._return[ids].astype(np.float32),
                "length": self._step[ids].copy(),
                "success": ends["success"][ids],
                "failure": ends["failure"][ids],
                "diverged": diverged[ids],
            }
            self._reset_envs(ids)
        return self._observe(), reward.astype(np.float32), ends["terminated"], ends["truncated"], info

    def _blows_and_ends(self, force, fmag, head, nail, sens, head_sub, diverged) -> dict[str, np.ndarray]:
        """The step's blow (:class:`.blows.Blows`) and how each episode ends: a failure contact, a
        knock before the beat (a failure too), its blows, the time limit or a diverged simulation."""
        cfg, n = self.cfg, self.num_envs
        contacts = (sens[:, :, self._s_fail] > 0).any(axis=1)  # (N, 3) in FAILURE_CONTACTS order
        failure = contacts.any(axis=1) & ~diverged
        blow = self.blows.step(force, fmag, head, nail, failure | diverged, head_sub)
        early = blow["knock"] & (self._step < cfg.strike_after_steps)  # before the beat: a failure
        failure |= early
        self._step += 1
        timeout = self._step >= cfg.episode_steps
        blows_done = blow["over"] & (self.blows.count >= cfg.max_blows) if cfg.max_blows > 0 else np.zeros(n, bool)
        terminated = blows_done | failure
        truncated = (timeout | diverged) & ~terminated
        done = terminated | truncated
        return {
            "blow": blow, "contacts": contacts, "failure": failure, "knock": blow["knock"] & ~early,
            "blows_done": blows_done, "terminated": terminated, "truncated": truncated, "done": done,
            # a knock before anything failed: a contact in the blow's trailing step does not undo it
            "success": done & (self.blows.count > 0) & ~diverged & ~early,
        }

    def _info(self, ends, terms, budget, rest, arm, force, fmag, qvel, nail, last, diverged) -> dict[str, Any]:
        failure = ends["failure"]
        info = {
            "reward_terms": terms,
            "knock": ends["knock"],  # a blow's force first passed knock_force in this step (it pays)
            "blows": self.blows.count.copy(),  # blows counted in the episode so far
            "knock_budget": budget,  # what a knock in this step is worth, relative to one at step 0
            "rest": rest,  # discounted steps that an episode ended by its blows in this step forgoes
            "success": ends["success"],
            "failure": failure,
            # which contact ended a failed episode (several can in one step)
            "failure_contacts": {k: ends["contacts"][:, i] & failure for i, k in enumerate(self.FAILURE_CONTACTS)},
            "keypoints": arm["keypoints"].astype(np.float32),
            "target": nail.astype(np.float32),
            "diverged": int(diverged.sum()),
        }
        if self.signals:
            info["signals"] = self._signals(ends["blow"], arm, force, fmag, qvel, last)
        else:
            self.blows.remember(arm["head_sub"], qvel[:, :, :7])
        return info

    def _signals(self, blow, arm, force, fmag, qvel, last) -> dict[str, np.ndarray]:
        """``info["signals"]``: the step's physics figures for evaluation's metrics (float32)."""
        dt = self.backend.timestep
        impact_speed, impact_qvel = self.blows.impact(fmag, arm["head_sub"], qvel[:, :, :7])
        power = arm["power"]
        return {
            "impulse": (force.sum(axis=1) * dt).astype(np.float32),  # N*s, every head-nail contact of the step
            "blow_impulse": blow["impulse"].astype(np.float32),  # N*s, the blow's contact only
            # its two phases (.blows): the first force pulse, then the arm pressing
            "impact_impulse": blow["impact_impulse"].astype(np.float32),  # N*s
            "pressing_impulse": blow["pressing_impulse"].astype(np.float32),  # N*s
            "impact_time": blow["impact_time"].astype(np.float32),  # s of the impact phase in this step
            "contact_time": blow["contact_time"].astype(np.float32),  # s of the blow's contact in this step
            "peak_force": fmag.max(axis=1).astype(np.float32),
            "force_trace": fmag.astype(np.float32),  # (N, nsub) |F| at every physics substep, N
            "energy": arm["energy"].astype(np.float32),
            # sum_i integral tau_i omega_i dt: the work the arm gets back while lowering counts against it
            "energy_signed": (power.sum(axis=(1, 2)) * dt).astype(np.float32),
            # sum_i integral max(tau_i omega_i, 0) dt, J: what motors without regeneration draw
            "energy_positive": (np.maximum(power, 0.0).sum(axis=(1, 2)) * dt).astype(np.float32),
            "impact_speed": impact_speed.astype(np.float32),  # m/s, head speed as it first touched the nail
            "impact_qvel_fraction": impact_qvel.astype(np.float32),  # |qd_i| / limit_i at that instant
            "torque": arm["torque"].mean(axis=1).astype(np.float32),
            "qvel": qvel[:, -1, :7].astype(np.float32),
            "qpos": self.backend.qpos[:, :7].astype(np.float32),  # rad, at the step's end
            "peak_qvel": arm["peak_qvel"].astype(np.float32),
            "head_pos": arm["keypoints"][:, HEAD].astype(np.float32),
            "nail_depth": last[:, self._s_depth.start].astype(np.float32),
        }

    def rest_of_episode(self, step: np.ndarray) -> np.ndarray:
        """:func:`.rewards.rest_of_episode` of this env's config."""
        return rewards.rest_of_episode(self.cfg, step)

    def knock_budget(self, step: np.ndarray) -> np.ndarray:
        """:func:`.rewards.knock_budget` of this env's config."""
        return rewards.knock_budget(self.cfg, step)

    # -- observations --------------------------------------------------------------------
    def targets(self) -> np.ndarray:
        """Current nail head positions (N, 3)."""
        return self.backend.sensordata[:, self._s_nail].astype(np.float32)

    def _target(self) -> np.ndarray:
        return self.backend.sensordata[:, self._s_nail]
