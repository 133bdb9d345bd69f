"""MuJoCo Warp backend: all ``num_envs`` worlds in one ``mujoco_warp`` model and data.

One compiled scene is put on the Warp device once (``mujoco_warp.put_model``) with the fields the
env randomises per episode batched per world (``actuator_gainprm``, ``actuator_biasprm``,
``geom_friction``: leading dimension ``num_envs`` instead of 1); one ``Data`` holds
``nworld = num_envs`` worlds. A control step is ``nsub`` calls of ``mujoco_warp.step``, each
followed by a device-side copy of the sensors and joint velocities into a (nsub, N, .) buffer,
so impulses and peak forces are accumulated over substeps exactly as on the CPU backend.

First version, honest about its copies: the env works in numpy, so after each control step the
substep buffers, qpos/qvel/act and sensors come to the host (``wp.array.numpy``; a view without a
copy on Warp's CPU device, one device->host copy per array on a GPU), and resets and per-episode
parameters go back with ``wp.array.assign``. Nothing crosses inside the substep loop.

Differences from :class:`hmamp.sim.backend.MujocoBackend` (same scene, same MJCF):

* Warp computes in float32 (MuJoCo CPU: float64); the returned arrays are float64 copies.
* A diverged world is not reset by the engine (MuJoCo CPU resets it and rollout stops); here
  a world with non-finite or |qvel| > 1e3 state is reported as diverged, as on the CPU.
* The Newton solver's warm start is cleared for a world whose state is set.
* Warp allocates contacts and constraint rows up front (``nconmax`` per world, ``njmax`` rows
  per world); a world that overflows them loses constraints, so it is reported as diverged
  (``Data.overflow``) and the env resets it. MuJoCo CPU grows its arena instead.
* Warp kernels compile on first use (about 70 s on a 2-core CPU for this scene) and are cached
  in Warp's kernel cache (``~/.cache/warp`` or ``$WARP_CACHE_PATH``).
"""

from __future__ import annotations

import numpy as np

import mujoco

from hmamp.errors import UserError
from hmamp.sim.backend import PhysicsBackend

BATCHED_FIELDS = ("actuator_gainprm", "actuator_biasprm", "geom_friction")
NJMAX = 128  # constraint rows per world: 4 per pyramidal contact, the nail's friction and limit
NCONMAX = 48  # contacts per world (mujoco_warp's default guess for this scene)
MAX_QVEL = 1e3  # rad/s or m/s: beyond it a world counts as diverged (as in MujocoBackend)


def import_warp():
    """``(warp, mujoco_warp)``, or a UserError naming what is missing."""
    try:
        import warp as wp
        import mujoco_warp as mjw
    except ImportError as e:  # pragma: no cover - depends on the install
        raise UserError(f"the warp backend needs mujoco-warp and warp-lang ({e})", "env.backend") from None
    if wp.config.log_level == wp.LOG_INFO:  # Warp's default prints every kernel it loads
        wp.config.log_level = wp.LOG_WARNING
    wp.init()
    return wp, mjw


class WarpBackend(PhysicsBackend):
    """``num_envs`` worlds of ``model`` on a Warp device (``device=None``: Warp's preferred one,
    a GPU where there is one, else the CPU)."""

    threads = 0  # no MuJoCo threads: Warp runs each kernel on its device (one core on the CPU device)

    def __init__(self, model: mujoco.MjModel, num_envs: int, device: str | None = None,
                 njmax: int = NJMAX, nconmax: int = NCONMAX) -> None:
        wp, mjw = import_warp()
        self._wp, self._mjw = wp, mjw
        self.device = wp.get_device(device) if device else wp.get_preferred_device()
        self.base_model = model
        self.num_envs = n = num_envs
        self.nq, self.nv, self.na, self.nu = model.nq, model.nv, model.na, model.nu
        self.nsensordata = model.nsensordata
        self.timestep = float(model.opt.timestep)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(model, batch_sizes={f: n for f in BATCHED_FIELDS})
            self.d = mjw.put_data(model, data, nworld=n, nconmax=nconmax, njmax=njmax)
        # constraints lost: the state that follows is not MuJoCo's (solver iteration limits are not)
        of = mjw.OverflowType
        self._lost = int(of.NEFC | of.NJMAX_NNZ | of.BROADPHASE | of.NARROWPHASE | of.CCD)
        self._mocap = {int(b): int(model.body_mocapid[b]) for b in np.flatnonzero(model.body_mocapid >= 0)}
        self._buf_sens = None
        self._buf_qvel = None

    # -- helpers ---------------------------------------------------------------------------
    def _update(self, arr, env_ids, values, cols=None) -> None:
        """``arr[env_ids(, cols)] = values`` on the device (one host round trip of ``arr``)."""
        host = arr.numpy().copy()
        ids = np.asarray(env_ids)
        if cols is None:
            host[ids] = values
        else:
            host[np.ix_(ids, *cols)] = values
        arr.assign(host)

    # -- state ---------------------------------------------------------------------------
    @property
    def qpos(self) -> np.ndarray:
        return self.d.qpos.numpy().astype(np.float64)

    @property
    def qvel(self) -> np.ndarray:
        return self.d.qvel.numpy().astype(np.float64)

    @property
    def act(self) -> np.ndarray:
        return self.d.act.numpy().astype(np.float64)

    @property
    def sensordata(self) -> np.ndarray:
        return self.d.sensordata.numpy().astype(np.float64)

    def set_state(self, env_ids, qpos, qvel, act) -> None:
        self._update(self.d.time, env_ids, 0.0)
        self._update(self.d.qpos, env_ids, qpos)
        self._update(self.d.qvel, env_ids, qvel)
        self._update(self.d.act, env_ids, act)
        self._update(self.d.qacc_warmstart, env_ids, 0.0)
        self._update(self.d.overflow, env_ids, 0)

    def set_act(self, env_ids, act) -> None:
        self._update(self.d.act, env_ids, act)

    # -- per-env model parameters ------------------------------------------------------------
    def set_body_pos(self, env_ids, body, pos) -> None:
        bid = self.base_model.body(body).id
        if bid not in self._mocap:
            raise ValueError(f"the warp backend moves mocap bodies only, {body!r} is not one")
        host = self.d.mocap_pos.numpy().copy()
        host[np.asarray(env_ids), self._mocap[bid]] = pos
        self.d.mocap_pos.assign(host)

    def set_actuator_params(self, env_ids, actuators, gainprm0, biasprm) -> None:
        acts = np.asarray(actuators)
        self._update(self.m.actuator_gainprm, env_ids, np.asarray(gainprm0)[..., None], (acts, np.array([0])))
        self._update(self.m.actuator_biasprm, env_ids, biasprm, (acts, np.arange(3)))

    def set_geom_friction(self, env_ids, geoms, sliding) -> None:
        host = self.m.geom_friction.numpy().copy()  # (N, ngeom) of vec3
        host[np.ix_(np.asarray(env_ids), np.asarray(geoms), [0])] = np.asarray(sliding)[..., None]
        self.m.geom_friction.assign(host)

    # -- stepping ------------------------------------------------------------------------
    def forward(self, env_ids) -> None:
        """Recompute positions, velocities and sensors of every world (one batched call: it
        changes no state, so the worlds not in ``env_ids`` keep theirs)."""
        with self._wp.ScopedDevice(self.device):
            self._mjw.forward(self.m, self.d)

    def step(self, ctrl, nsub):
        wp, mjw, n = self._wp, self._mjw, self.num_envs
        if self._buf_sens is None or self._buf_sens.shape[0] != nsub:
            self._buf_sens = wp.zeros((nsub, n, self.nsensordata), dtype=float, device=self.device)
            self._buf_qvel = wp.zeros((nsub, n, self.nv), dtype=float, device=self.device)
        self.d.ctrl.assign(np.asarray(ctrl, np.float32))
        with wp.ScopedDevice(self.device):
            for k in range(nsub):
                mjw.step(self.m, self.d)
                wp.copy(self._buf_sens[k], self.d.sensordata)
                wp.copy(self._buf_qvel[k], self.d.qvel)
        sens = self._buf_sens.numpy().transpose(1, 0, 2).astype(np.float64)
        qvel = self._buf_qvel.numpy().transpose(1, 0, 2).astype(np.float64)
        state = np.concatenate([self.d.qpos.numpy(), self.d.qvel.numpy(), self.d.act.numpy()], axis=1)
        diverged = ~np.isfinite(state).all(axis=1) | ~np.isfinite(sens).all(axis=(1, 2))
        diverged |= (self.d.overflow.numpy() & self._lost) != 0
        diverged |= np.abs(np.nan_to_num(state[:, self.nq:self.nq + self.nv], nan=np.inf)).max(axis=1) > MAX_QVEL
        return sens, qvel, diverged

    def close(self) -> None:
        self._buf_sens = self._buf_qvel = None
