"""A scripted lift-and-strike in joint space: inverse kinematics for head poses, then actions.

Used by tests and rendering (the DPPCP baseline lives in ``hmamp.baselines``). The head is
put straight above the nail (face down), then driven straight down through the nail head.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hmamp.motion.features import level_surface, strike_plane_rotation
from hmamp.sim import gen3
from hmamp.sim.ik import joint_ranges, solve_pose


def solve_ik(model: mujoco.MjModel, head_target: np.ndarray, q0: np.ndarray | None = None,
             iters: int = 200, site: str = "head", pitch: float = 0.0, frame: np.ndarray | None = None) -> np.ndarray:
    """Joint angles (7,) that put ``site`` at ``head_target`` with the hammer face down and the
    handle pointing radially away from the base (damped least squares, position + orientation).
    ``pitch`` (rad) tilts the hammer about the horizontal axis across the strike plane: positive
    raises the handle's far end (the face turns toward the base, as at the top of a wind-up).
    ``frame`` (3, 3): the strike frame's axes in the world, as columns; "down" and "radial" are
    then its -z and +x (a wall nail's frame turns the face toward the wall). ``None``: the
    table's, yawed toward ``head_target``."""
    if frame is None:
        yaw = np.arctan2(head_target[1], head_target[0])
        c, s = np.cos(yaw), np.sin(yaw)
        frame = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    cp, sp = np.cos(pitch), np.sin(pitch)
    r_pitch = np.array([[cp, 0, -sp], [0, 1.0, 0], [sp, 0, cp]])  # about -y: x tilts up
    r_target = frame @ r_pitch  # hammer axes: x radial, z up
    arm = np.arange(7)
    lo, hi = joint_ranges(model, arm)
    return solve_pose(model, mujoco.MjData(model), model.site(site).id, gen3.HOME_QPOS if q0 is None else q0,
                      head_target, r_target, qadr=arm, dofs=arm, iters=iters, orientation_weight=0.3,
                      damping=1e-4, lo=lo, hi=hi, tol=1e-5)


def strike_plan(model: mujoco.MjModel, target: np.ndarray, lift: float = 0.30, through: float = 0.03,
                speed: float = 0.6, control_dt: float = 0.02, wait_steps: int = 15, hold_steps: int = 20,
                axis=(0.0, 0.0, 1.0), frame: np.ndarray | None = None, home: np.ndarray = gen3.HOME_QPOS) -> np.ndarray:
    """Joint targets (T, 7), one per control step, along straight head lines: from the ``home``
    pose to ``lift`` m above ``target`` (the nail head, or any point) along the nail's outward
    ``axis``, a wait, then straight in at ``speed`` m/s to ``through`` m past it, and a hold
    there; the hammer held as :func:`solve_ik` holds it in ``frame``. Each waypoint is an IK
    solution warm-started from the previous one, so the joints stay synchronised along the line."""
    data = mujoco.MjData(model)
    data.qpos[:7] = home
    mujoco.mj_kinematics(model, data)
    start = data.site("head").xpos.copy()
    axis = np.asarray(axis, np.float64)
    above = target + lift * axis
    bottom = target - through * axis
    step = speed * control_dt
    points = []
    for a, b in ((start, above), (above, bottom)):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        points.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    q = np.array(home, np.float64)
    plan = []
    for k, seg in enumerate(points):
        for p in seg:
            q = solve_ik(model, p, q0=q, iters=50, frame=frame)
            plan.append(q)
        plan.extend([q] * (wait_steps if k == 0 else hold_steps))
    return np.array(plan)


def plan_to_actions(plan: np.ndarray, default_qpos: np.ndarray, action_scale: float = 0.5) -> np.ndarray:
    """Invert ``q_des = default + action_scale * action``."""
    return ((plan - default_qpos) / action_scale).astype(np.float32)


def stack_plans(plans: list[np.ndarray]) -> np.ndarray:
    """(T, N, 7) from per-env plans of different lengths, each held at its last pose."""
    t = max(len(p) for p in plans)
    return np.stack([np.concatenate([p, np.repeat(p[-1:], t - len(p), axis=0)]) for p in plans], axis=1)


def scripted_strike_actions(env, lift: float = 0.30, speed: float = 0.3, aim_offset: np.ndarray | None = None) -> np.ndarray:
    """Actions (T, N, 7) that strike every env's current nail (``aim_offset`` (N, 3) shifts the aim)
    along its outward axis (``env.target_axis``), the hammer held in the nail's strike frame."""
    targets = env.targets().astype(np.float64)
    if aim_offset is not None:
        targets = targets + aim_offset
    level = level_surface(env.target_axis)  # the table's frame follows each head target
    plans = [strike_plan(env.model, t, lift=lift, speed=speed, control_dt=env.cfg.control_dt, axis=env.target_axis,
                         frame=None if level else strike_plane_rotation(np.zeros(3), t, env.target_axis).T,
                         home=env.HOME_QPOS) for t in targets]
    return plan_to_actions(stack_plans(plans), env.default_qpos, env.cfg.action_scale)
