"""The policy's action -> the next joint reference, exactly as :class:`hmamp.sim.env.HammerEnv` maps it.

The env keeps this mapping in private methods; this is the deploy loop's copy of it, written
from the sidecar's figures and checked step by step against the env in
``tests/test_deploy_actions.py`` (so the two cannot drift apart unnoticed). The reference it
moves from is the one the safety layer last let out, not the one the policy asked for.
"""

from __future__ import annotations

import numpy as np

from hmamp.sim.task_space import HeadJacobian, joint_velocities


class ActionMap:
    """``step(action, q_ref, v_ref) -> (q_ref', v_ref')``: rad, rad/s, (7,) each, one control period.

    ``meta`` is an exported policy's sidecar; ``model`` the MuJoCo scene (for the head Jacobian
    in cartesian mode).
    """

    def __init__(self, meta: dict, model) -> None:
        a, lim = meta["action"], meta["limits"]
        self.mode = a["mode"]
        if self.mode not in ("cartesian", "absolute", "relative"):
            raise ValueError(f"unknown action mode {self.mode!r}")
        self.dt = float(meta["control"]["dt_s"])
        self.clip = float(a["clip"])
        self.scale = float(a["action_scale"])
        self.rel_scale = float(a["relative_scale"]) if a.get("relative_scale") is not None else None
        self.head_speed, self.turn_rate, self.null_gain = float(a["head_speed"]), float(a["turn_rate"]), float(a["null_gain"])
        self.damping = float(a["jacobian_damping"])
        self.home = np.asarray(meta["home_qpos"], np.float64)
        self.vmax = float(a["reference_speed_fraction"]) * np.asarray(lim["velocity"], np.float64)
        self.amax = np.asarray(lim["acceleration"], np.float64)
        self.q_lo = np.array([-np.inf if x is None else x for x in lim["position_lower"]])
        self.q_hi = np.array([np.inf if x is None else x for x in lim["position_upper"]])
        self.jacobian = HeadJacobian(model) if self.mode == "cartesian" else None

    def step(self, action: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = np.clip(np.asarray(action, np.float32), -self.clip, self.clip).astype(np.float64)
        q_ref = np.asarray(q_ref, np.float64)
        v_ref = np.asarray(v_ref, np.float64)
        if self.mode == "cartesian":
            twist = np.concatenate([self.head_speed * a[:3], self.turn_rate * a[3:]])[None]
            qd = joint_velocities(self.jacobian(q_ref[None]), twist, q_ref[None], self.home, self.null_gain, self.damping)[0]
            return self._velocity(qd, q_ref, v_ref)
        q_des = q_ref + self.rel_scale * a if self.mode == "relative" else self.home + self.scale * a
        return self._target(np.clip(q_des, self.q_lo, self.q_hi), q_ref, v_ref)

    def _velocity(self, qd, q_ref, v_ref):
        # HammerEnv._reference_velocity: speed and its change scaled down as a whole
        qd = qd / max(float((np.abs(qd) / self.vmax).max()), 1.0)
        dv = qd - v_ref
        qd = v_ref + dv / max(float((np.abs(dv) / (self.amax * self.dt)).max()), 1.0)
        q = np.clip(q_ref + qd * self.dt, self.q_lo, self.q_hi)
        return q, (q - q_ref) / self.dt

    def _target(self, q_des, q_ref, v_ref):
        # HammerEnv._reference: toward q_des within speed and acceleration, stopping in time
        err = q_des - q_ref
        cap = np.minimum(self.vmax, np.sqrt(2.0 * self.amax * np.abs(err)))
        v = np.clip(err / self.dt, -cap, cap)
        v = np.clip(v, v_ref - self.amax * self.dt, v_ref + self.amax * self.dt)
        v = np.clip(v, -self.vmax, self.vmax)
        return q_ref + v * self.dt, v
