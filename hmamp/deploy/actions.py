"""The policy's action -> the next joint reference, as :class:`hmamp.tasks.hammer.env.HammerEnv` maps it.

Both use :mod:`hmamp.sim.reference` (one source for the rate-limited reference), here with the
sidecar's figures; ``tests/test_deploy_parity.py`` checks the two step by step. The reference it
moves from is the one the safety layer last let out, not the one the policy asked for.
"""

from __future__ import annotations

import numpy as np

from hmamp.sim.reference import at_velocity, toward_target
from hmamp.sim.task_space import HeadJacobian, joint_velocities


class ActionMap:
    """``step(action, q_ref, v_ref) -> (q_ref', v_ref')``: rad, rad/s, (7,) each, one control period.

    ``meta`` is an exported policy's sidecar; ``model`` the MuJoCo scene (for the head Jacobian
    in cartesian mode).
    """

    def __init__(self, meta: dict, model) -> None:
        a, lim = meta["action"], meta["limits"]
        self.mode = a["mode"]
        if self.mode not in ("cartesian", "absolute"):
            raise ValueError(f"unknown action mode {self.mode!r}")
        self.dt = float(meta["control"]["dt_s"])
        self.clip = float(a["clip"])
        self.scale = float(a["action_scale"])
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
            return at_velocity(qd, q_ref, v_ref, self.vmax, self.amax, self.dt, self.q_lo, self.q_hi)
        q_des = np.clip(self.home + self.scale * a, self.q_lo, self.q_hi)
        return toward_target(q_des, q_ref, v_ref, self.vmax, self.amax, self.dt)
