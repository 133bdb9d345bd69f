"""Physics backends: the small interface that :class:`hmamp.tasks.hammer.env.HammerEnv` needs.

A backend holds ``num_envs`` copies of one compiled scene and steps them together. The env only
talks to it through this interface (set states and controls, step N substeps, read sensors
per substep, change per-env model parameters), so a MuJoCo Warp backend can replace the CPU one
without touching observations or rewards.

:class:`MujocoBackend` keeps one ``MjModel`` per environment (per-episode friction and PD-gain
randomization change model parameters; a copy of this model is ~0.2 MB and costs nothing
per step) and steps all of them with ``mujoco.rollout`` in C threads, once per control step.
The rollout returns the sensors after every substep, so impulses and peak forces are
accumulated over substeps without a Python loop per substep.
"""

from __future__ import annotations

import abc
import copy
import os

import mujoco
import numpy as np
from mujoco import rollout


class PhysicsBackend(abc.ABC):
    """Batched physics of ``num_envs`` copies of one scene."""

    num_envs: int
    nq: int
    nv: int
    na: int
    nu: int
    nsensordata: int
    timestep: float

    @abc.abstractmethod
    def set_state(self, env_ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray) -> None:
        """Set positions, velocities and actuator activations of some envs (time reset to 0)."""

    @abc.abstractmethod
    def set_act(self, env_ids: np.ndarray, act: np.ndarray) -> None:
        """Overwrite the actuator activations (the servo set points) of some envs."""

    @abc.abstractmethod
    def set_body_pos(self, env_ids: np.ndarray, body: str, pos: np.ndarray) -> None:
        """Move a mocap/world-fixed body per env (the nail block)."""

    @abc.abstractmethod
    def set_actuator_params(self, env_ids: np.ndarray, actuators: np.ndarray, gainprm0: np.ndarray, biasprm: np.ndarray) -> None:
        """Per env: ``gainprm[:, 0]`` (n, k) and ``biasprm[:, :3]`` (n, k, 3) of actuators ``actuators``."""

    @abc.abstractmethod
    def set_geom_friction(self, env_ids: np.ndarray, geoms: np.ndarray, sliding: np.ndarray) -> None:
        """Per env sliding friction (n, k) of geoms ``geoms``."""

    @abc.abstractmethod
    def forward(self, env_ids: np.ndarray) -> None:
        """Recompute the sensors of ``env_ids`` at their current state."""

    @abc.abstractmethod
    def step(self, ctrl: np.ndarray, nsub: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hold ``ctrl`` (N, nu) for ``nsub`` substeps in every env.

        Returns ``(sensordata (N, nsub, nsensordata), qvel (N, nsub, nv), diverged (N,) bool)``;
        a diverged env's state is garbage and must be reset by the caller.
        """

    @property
    @abc.abstractmethod
    def qpos(self) -> np.ndarray: ...

    @property
    @abc.abstractmethod
    def qvel(self) -> np.ndarray: ...

    @property
    @abc.abstractmethod
    def act(self) -> np.ndarray: ...

    @property
    @abc.abstractmethod
    def sensordata(self) -> np.ndarray:
        """Sensors after the last step/forward, (N, nsensordata)."""


class MujocoBackend(PhysicsBackend):
    """CPU MuJoCo: per-env MjModel copies, ``mujoco.rollout`` with ``threads`` C threads."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, threads: int = 0) -> None:
        self.base_model = model
        self.num_envs = num_envs
        self.models = [copy.copy(model) for _ in range(num_envs)]
        self.threads = max(1, min(threads or (os.cpu_count() or 1), num_envs))
        self._datas = [mujoco.MjData(model) for _ in range(self.threads)]
        self._pool = rollout.Rollout(nthread=self.threads if self.threads > 1 else 0)
        self.nq, self.nv, self.na, self.nu = model.nq, model.nv, model.na, model.nu
        self.nsensordata = model.nsensordata
        self.timestep = float(model.opt.timestep)
        self._spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.nstate = mujoco.mj_stateSize(model, self._spec)
        self._state = np.zeros((num_envs, self.nstate))
        self._sensordata = np.zeros((num_envs, self.nsensordata))
        self._iq = slice(1, 1 + self.nq)
        self._iv = slice(self._iq.stop, self._iq.stop + self.nv)
        self._ia = slice(self._iv.stop, self._iv.stop + self.na)
        self._out_state: np.ndarray | None = None
        self._out_sens: np.ndarray | None = None

    # -- state ---------------------------------------------------------------------------
    @property
    def qpos(self) -> np.ndarray:
        return self._state[:, self._iq]

    @property
    def qvel(self) -> np.ndarray:
        return self._state[:, self._iv]

    @property
    def act(self) -> np.ndarray:
        return self._state[:, self._ia]

    @property
    def sensordata(self) -> np.ndarray:
        return self._sensordata

    def set_state(self, env_ids, qpos, qvel, act) -> None:
        self._state[env_ids, 0] = 0.0
        self._state[env_ids, self._iq] = qpos
        self._state[env_ids, self._iv] = qvel
        self._state[env_ids, self._ia] = act

    def set_act(self, env_ids, act) -> None:
        self._state[env_ids, self._ia] = act

    # -- per-env model parameters ------------------------------------------------------------
    def set_body_pos(self, env_ids, body, pos) -> None:
        bid = self.base_model.body(body).id
        for k, i in enumerate(np.asarray(env_ids)):
            self.models[i].body_pos[bid] = pos[k]

    def set_actuator_params(self, env_ids, actuators, gainprm0, biasprm) -> None:
        for k, i in enumerate(np.asarray(env_ids)):
            m = self.models[i]
            m.actuator_gainprm[actuators, 0] = gainprm0[k]
            m.actuator_biasprm[actuators, :3] = biasprm[k]

    def set_geom_friction(self, env_ids, geoms, sliding) -> None:
        for k, i in enumerate(np.asarray(env_ids)):
            self.models[i].geom_friction[geoms, 0] = sliding[k]

    # -- stepping ------------------------------------------------------------------------
    def forward(self, env_ids) -> None:
        d = self._datas[0]
        for i in np.asarray(env_ids):
            m = self.models[i]
            mujoco.mj_setState(m, d, self._state[i], self._spec)
            for b in np.flatnonzero(m.body_mocapid >= 0):
                d.mocap_pos[m.body_mocapid[b]] = m.body_pos[b]
                d.mocap_quat[m.body_mocapid[b]] = m.body_quat[b]
            mujoco.mj_forward(m, d)
            self._sensordata[i] = d.sensordata

    def step(self, ctrl, nsub):
        n = self.num_envs
        if self._out_state is None or self._out_state.shape[1] != nsub:
            self._out_state = np.empty((n, nsub, self.nstate))
            self._out_sens = np.empty((n, nsub, self.nsensordata))
        ctrl = np.ascontiguousarray(np.broadcast_to(ctrl[:, None, :], (n, nsub, self.nu)), dtype=np.float64)
        t0 = self._state[:, 0].copy()
        self._pool.rollout(
            self.models, self._datas, self._state, ctrl, nstep=nsub, skip_checks=True,
            state=self._out_state, sensordata=self._out_sens,
        )
        last = self._out_state[:, -1]
        # MuJoCo resets a diverging data (time back to 0) and rollout then stops: time tells.
        expected = t0 + nsub * self.timestep
        diverged = ~np.isfinite(last).all(axis=1) | (np.abs(last[:, 0] - expected) > 0.5 * self.timestep)
        diverged |= np.abs(last[:, self._iv]).max(axis=1) > 1e3
        self._state[:] = last
        self._sensordata[:] = self._out_sens[:, -1]
        return self._out_sens, self._out_state[:, :, self._iv], diverged

    def close(self) -> None:
        self._pool.close()
