"""Inverse kinematics of one site, position and orientation: the one solver of the project
(the scripted strike, the reference start poses and DPPCP's planner call it).

Damped least squares on ``mj_jacSite``, each step the same solve as the cartesian action's
(:func:`hmamp.sim.task_space.joint_velocities`): the error twist (m, and rad times
``orientation_weight`` m/rad) mapped to a joint step, plus a pull toward ``home`` in the
Jacobian's null space.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hmamp.sim.task_space import joint_velocities


def rotation_error(rot: np.ndarray, want: np.ndarray) -> np.ndarray:
    """The small-angle rotation (3,) rad that takes frame ``rot`` (3, 3) to ``want`` (3, 3)."""
    return 0.5 * np.cross(rot.T, want.T).sum(axis=0)


def solve_pose(model: mujoco.MjModel, data: mujoco.MjData, site: int, q: np.ndarray, position: np.ndarray,
               rotation: np.ndarray, *, qadr: np.ndarray, dofs: np.ndarray, iters: int, orientation_weight: float,
               damping: float, lo: np.ndarray, hi: np.ndarray, home: np.ndarray | None = None,
               null_gain: float = 0.0, tol: float = 0.0) -> np.ndarray:
    """Joint angles (7,) rad from ``q`` that put site ``site`` at ``position`` (3,) m with frame
    ``rotation`` (3, 3), after ``iters`` steps or once the weighted error is below ``tol``.

    ``qadr``/``dofs``: the arm's qpos and dof addresses in ``model``; ``damping``: lambda^2 on
    J J^T; ``lo``/``hi`` (7,) rad the joint ranges (inf where unlimited); ``null_gain`` (per
    step) pulls toward ``home`` without moving the site. ``data`` is scratch (its qpos is set)."""
    q = np.array(q, dtype=np.float64)
    home = q if home is None else np.asarray(home, np.float64)
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for _ in range(iters):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        rot = data.site_xmat[site].reshape(3, 3)
        err = np.concatenate([position - data.site_xpos[site], orientation_weight * rotation_error(rot, rotation)])
        if tol > 0 and np.linalg.norm(err) < tol:
            break
        mujoco.mj_jacSite(model, data, jp, jr, site)
        jac = np.vstack([jp[:, dofs], orientation_weight * jr[:, dofs]])
        q = np.clip(q + joint_velocities(jac[None], err[None], q[None], home[None], null_gain, damping)[0], lo, hi)
    return q


def joint_ranges(model: mujoco.MjModel, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) rad of ``joints``, -inf/inf where a joint is unlimited."""
    limited = model.jnt_limited[joints].astype(bool)
    return (np.where(limited, model.jnt_range[joints, 0], -np.inf), np.where(limited, model.jnt_range[joints, 1], np.inf))
