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

    The arm's forward kinematics for all N poses at once in NumPy, from the compiled model's body
    offsets and hinge axes (the chain from the world to the site's body), then the hinge columns
    ``axis x (site - anchor)`` and ``axis``: what ``mj_jacSite`` gives (a test compares them), without
    a Python loop of MuJoCo calls over the envs.
    """

    def __init__(self, model: mujoco.MjModel, site: str = "head") -> None:
        sid = model.site(site).id
        chain, b = [], int(model.site_bodyid[sid])
        while b > 0:
            chain.append(b)
            b = int(model.body_parentid[b])
        # world to site: (offset (3,) m, rotation (3, 3), hinge or None), a hinge as
        # (axis (3,), anchor (3,) m, qpos index, qpos0, the axis' cross-product matrix K and K @ K)
        self._bodies = []
        for b in reversed(chain):
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, model.body_quat[b])
            joints = range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b])
            hinges = [j for j in joints if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
            if len(hinges) != len(joints) or len(hinges) > 1 or (hinges and model.jnt_qposadr[hinges[0]] >= 7):
                raise ValueError(f"body {model.body(b).name!r}: the head chain must be the arm's 7 hinges")
            j = hinges[0] if hinges else None
            hinge = None
            if j is not None:
                ax = model.jnt_axis[j].copy()
                skew = np.array([[0.0, -ax[2], ax[1]], [ax[2], 0.0, -ax[0]], [-ax[1], ax[0], 0.0]])
                k = int(model.jnt_qposadr[j])
                hinge = (ax, model.jnt_pos[j].copy(), k, float(model.qpos0[k]), skew, skew @ skew)
            self._bodies.append((model.body_pos[b].copy(), rot.reshape(3, 3), hinge))
        self._site_pos = model.site_pos[sid].copy()
        if sum(1 for *_, h in self._bodies if h is not None) != 7:
            raise ValueError("the head chain must hold the arm's 7 hinges")

    def __call__(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, np.float64)
        n = len(q)
        pos, rot = np.zeros((n, 3)), np.tile(np.eye(3), (n, 1, 1))
        axes, anchors = np.empty((n, 7, 3)), np.empty((n, 7, 3))
        # (n, 3, 3) by a fixed (3, 3) as one (3n, 3) product: BLAS, not n small ones
        for offset, body_rot, hinge in self._bodies:
            flat = rot.reshape(-1, 3)
            pos = pos + (flat @ offset).reshape(n, 3)
            rot = (flat @ body_rot).reshape(n, 3, 3)
            if hinge is not None:
                axis, anchor, k, q0, skew, skew2 = hinge
                flat = rot.reshape(-1, 3)
                world_anchor = pos + (flat @ anchor).reshape(n, 3)
                axes[:, k], anchors[:, k] = (flat @ axis).reshape(n, 3), world_anchor
                # Rodrigues: R = I + sin(angle) K + (1 - cos(angle)) K^2
                angle = q[:, k] - q0
                rot = (rot + np.sin(angle)[:, None, None] * (flat @ skew).reshape(n, 3, 3)
                       + (1.0 - np.cos(angle))[:, None, None] * (flat @ skew2).reshape(n, 3, 3))
                pos = world_anchor - (rot.reshape(-1, 3) @ anchor).reshape(n, 3)
        site = pos + (rot.reshape(-1, 3) @ self._site_pos).reshape(n, 3)
        out = np.empty((n, 6, 7))
        out[:, :3] = np.swapaxes(np.cross(axes, site[:, None, :] - anchors), 1, 2)
        out[:, 3:] = np.swapaxes(axes, 1, 2)
        return out


def joint_velocities(jac: np.ndarray, twist: np.ndarray, q: np.ndarray, q_home: np.ndarray,
                     null_gain: float, damping: float = DAMPING) -> np.ndarray:
    """Joint velocities ``(N, 7)`` rad/s giving ``twist (N, 6)`` (m/s, rad/s) at Jacobians
    ``jac (N, 6, 7)``, plus ``null_gain`` (1/s) times the way home ``q_home - q`` projected
    into the null space (it changes the arm's posture, not the head's motion)."""
    # pinv twist + (I - pinv J) home = home + pinv (twist - J home), pinv = J^T (J J^T + damping I)^-1
    jt = np.swapaxes(jac, 1, 2)
    home = null_gain * (q_home - q)
    rest = twist - (jac @ home[:, :, None])[:, :, 0]
    x = np.linalg.solve(jac @ jt + damping * np.eye(6), rest[:, :, None])
    return home + (jt @ x)[:, :, 0]
