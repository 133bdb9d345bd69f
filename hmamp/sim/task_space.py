"""Task-space control: the hammer head's twist to joint velocities (``action_mode="cartesian"``).

The policy commands how the head moves (m/s, world frame) and how the hammer turns (rad/s);
damped least squares on MuJoCo's site Jacobian (``mj_jacSite``) turns that into joint
velocities, with the arm's redundant seventh degree of freedom pulled toward the home pose in
the Jacobian's null space. The env then scales the result as a whole into the joint speed
limits, so the head keeps the commanded direction (a straight strike stays straight) and only
its speed drops. Kinova's own controller offers the same interface (twist commands).
"""

from __future__ import annotations

import mujoco
import numpy as np

DAMPING = 1e-2  # damped least squares: lambda^2 on J J^T (m^2, rad^2), keeps singular poses bounded


class HeadJacobian:
    """Jacobians ``(N, 6, 7)`` of the head site (linear rows first) at arm joint angles ``(N, 7)``.

    Kinematics only, so one private ``MjData`` of the scene serves every env.
    """

    def __init__(self, model: mujoco.MjModel, site: str = "head") -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.site = model.site(site).id
        self._jp = np.zeros((3, model.nv))
        self._jr = np.zeros((3, model.nv))

    def __call__(self, q: np.ndarray) -> np.ndarray:
        m, d = self.model, self.data
        out = np.empty((len(q), 6, 7))
        for i, qi in enumerate(q):
            d.qpos[:7] = qi
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_jacSite(m, d, self._jp, self._jr, self.site)
            out[i, :3] = self._jp[:, :7]
            out[i, 3:] = self._jr[:, :7]
        return out


def joint_velocities(jac: np.ndarray, twist: np.ndarray, q: np.ndarray, q_home: np.ndarray,
                     null_gain: float, damping: float = DAMPING) -> np.ndarray:
    """Joint velocities ``(N, 7)`` rad/s giving ``twist (N, 6)`` (m/s, rad/s) at Jacobians
    ``jac (N, 6, 7)``, plus ``null_gain`` (1/s) times the way home ``q_home - q`` projected
    into the null space (it changes the arm's posture, not the head's motion)."""
    jt = np.swapaxes(jac, 1, 2)
    jjt = jac @ jt + damping * np.eye(6)
    pinv = jt @ np.linalg.inv(jjt)  # (N, 7, 6)
    qd = (pinv @ twist[:, :, None])[:, :, 0]
    home = null_gain * (q_home - q)
    qd += home - (pinv @ (jac @ home[:, :, None]))[:, :, 0]
    return qd
