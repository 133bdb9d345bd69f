"""Start poses along a reference swing: reference state initialisation (Peng et al., AMP).

A table of joint angles, one per (table row, reference frame), that put the hammer head where
the reference puts it relative to the point struck, in the nail's strike frame, with the hammer
pitched as the reference's tool axis. A task gives the rows' nails, their keys and its frame:
for the table nail a row per distance from the base, on its +x side, and nails anywhere else
are served by turning joint 1 (a vertical axis through the base origin) toward the nail; for the
wall nail a row per place on the board (y, z), no turn.
:func:`motion_start_poses` makes the table from the motion clips of a run (both halves of the
concept live here). Training episodes can start from these poses (``EnvConfig.start_pose_fraction``): the learner
then meets the raised, wound-up states of a human swing from the first iteration. With the
reference's head velocities given, the table also holds the joint velocities that move the hammer
as the reference does there (``EnvConfig.start_pose_velocity``): starts in mid-swing.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hmamp.motion.dataset import clip_features
from hmamp.motion.features import HEAD_POSITION, TOOL_AXIS
from hmamp.sim import gen3
from hmamp.tasks.hammer.scripted import solve_ik
from hmamp.sim.task_space import HeadJacobian, joint_velocities

MAX_POSITION_ERROR = 0.02  # m: reference frames the arm cannot reach closer than this are dropped
MIN_HEAD_HEIGHT = 0.05  # m above the nail: lower frames would start on (or in) the nail
FRAME_STRIDE = 2  # every other 50 Hz frame: neighbours differ by millimetres
NUM_RADII = 6  # nail distances in the table


@dataclass
class StartPoses:
    """``poses (R, M, 7)`` rad for the nails of the rows, keyed by ``rows (R,)`` or ``(R, D)`` (the
    hammer task's distance from the base, m; the wall nail's place on the board, y and z, m), and
    the reference frames they come from (``frames (M,)``, indices into the offsets given).
    ``velocities (R, M, 7)`` rad/s: the joint velocities of the reference there (zeros when
    none were given; a turn of joint 1 toward the nail leaves them unchanged).
    ``yaw_sign``: +1 if joint 1 turns the arm counter-clockwise seen from above, else -1."""

    rows: np.ndarray
    poses: np.ndarray
    frames: np.ndarray
    yaw_sign: float
    velocities: np.ndarray | None = None

    def sample(self, keys: np.ndarray, turn: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One random reference pose (k, 7) rad per nail, from the row nearest its key (k,) or
        (k, D), turned by ``turn`` (k,) rad about the base's vertical axis toward it, and its joint
        velocities (k, 7) rad/s."""
        rows = self.rows.reshape(len(self.rows), -1)
        keys = np.asarray(keys, np.float64).reshape(len(turn), -1)
        ri = np.argmin(np.linalg.norm(rows[None] - keys[:, None], axis=2), axis=1)
        mi = rng.integers(0, self.poses.shape[1], len(ri))
        q = self.poses[ri, mi].copy()
        q[:, 0] += self.yaw_sign * np.asarray(turn)
        qd = np.zeros_like(q) if self.velocities is None else self.velocities[ri, mi].copy()
        return q, qd


def tool_pitch(tool_axis: np.ndarray) -> np.ndarray:
    """Pitch (rad) of tool-axis directions ``(..., 3)`` in the strike-plane frame: 0 pointing
    along +x (toward and past the target), positive tilted up."""
    return np.arctan2(tool_axis[..., 2], tool_axis[..., 0])


def joint_velocity(jacobian: HeadJacobian, q: np.ndarray, head_velocity: np.ndarray, pitch_rate: float,
                   frame: np.ndarray = np.eye(3)) -> np.ndarray:
    """Joint velocities (7,) rad/s that move the head at ``head_velocity (3,)`` m/s and pitch the
    hammer at ``pitch_rate`` rad/s (:func:`tool_pitch`), both in the strike frame whose axes in
    the world are the columns of ``frame`` (3, 3), at joint angles ``q``: the minimum-norm (damped
    least squares) solution for the head's 6-D twist, with no roll or yaw rate of the hammer."""
    twist = np.concatenate([frame @ head_velocity, frame @ [0.0, -pitch_rate, 0.0]])  # pitching up turns about -y
    q = np.asarray(q, np.float64)[None]
    return joint_velocities(jacobian(q), twist[None], q, q, null_gain=0.0, damping=1e-6)[0]


def reference_start_poses(model: mujoco.MjModel, head_offsets: np.ndarray, pitches: np.ndarray,
                          rows: np.ndarray, nails: np.ndarray, head_velocities: np.ndarray | None = None,
                          pitch_rates: np.ndarray | None = None, frame: np.ndarray | None = None,
                          home: np.ndarray = gen3.HOME_QPOS) -> StartPoses:
    """Solve the table. ``head_offsets (M, 3)`` m, head minus target in the strike frame;
    ``pitches (M,)`` rad (:func:`tool_pitch`); the rows' keys ``rows (R,)`` or ``(R, D)`` and nail heads
    ``nails (R, 3)`` m (on the base's +x side); ``frame`` (3, 3) the strike frame's axes in the
    world, as columns (``None``: the table's, yawed toward each head target, as
    :func:`hmamp.tasks.hammer.scripted.solve_ik`); ``home`` (7,) rad the first warm start.
    ``head_velocities (M, 3)`` m/s and ``pitch_rates (M,)`` rad/s, if given, fill the table's
    joint velocities (:func:`joint_velocity`).

    Frames that some radius cannot reach within ``MAX_POSITION_ERROR`` are dropped for all radii.
    Raises ``ValueError`` when none is left.
    """
    head_offsets = np.asarray(head_offsets, np.float64)
    nails, home = np.asarray(nails, np.float64), np.asarray(home, np.float64)
    data = mujoco.MjData(model)
    sid = model.site("head").id
    poses = np.zeros((len(nails), len(head_offsets), 7))
    ok = np.ones(len(head_offsets), bool)
    for i, nail in enumerate(nails):
        q = home.copy()
        for m in np.argsort(head_offsets[:, 2]):  # low to high, each warm-started from the last
            target = nail + (head_offsets[m] if frame is None else frame @ head_offsets[m])
            best, best_err = q, np.inf
            for start in (q, home):  # the warm start can sit in a worse branch
                cand = solve_ik(model, target, start, pitch=float(pitches[m]), frame=frame)
                data.qpos[:7] = cand
                mujoco.mj_kinematics(model, data)
                err = np.linalg.norm(data.site_xpos[sid] - target)
                if err < best_err:
                    best, best_err = cand, err
                if err <= MAX_POSITION_ERROR:
                    break
            ok[m] &= best_err <= MAX_POSITION_ERROR
            poses[i, m] = q = best
    if not ok.any():
        raise ValueError("no reference frame is reachable by the arm")
    keep = np.flatnonzero(ok)
    yaw_sign = float(np.sign(data.xaxis[model.jnt("joint_1").id][2]))  # the world z of joint 1's axis
    velocities = None
    if head_velocities is not None:
        rates = np.zeros(len(head_offsets)) if pitch_rates is None else np.asarray(pitch_rates, np.float64)
        jacobian = HeadJacobian(model)
        axes = np.eye(3) if frame is None else frame
        velocities = np.array([[joint_velocity(jacobian, poses[i, m], head_velocities[m], rates[m], axes) for m in keep]
                               for i in range(len(nails))]).reshape(len(nails), len(keep), 7)
    return StartPoses(np.asarray(rows, np.float64), poses[:, keep], keep, yaw_sign, velocities)


def motion_start_poses(model: mujoco.MjModel, env_cfg, clips, time_scale: float, rows: np.ndarray, nails: np.ndarray,
                       frame: np.ndarray | None = None, home: np.ndarray = gen3.HOME_QPOS) -> StartPoses:
    """The arm's poses for the frames of ``clips`` (loaded :class:`hmamp.motion.clip.Clip`; head
    >= ``MIN_HEAD_HEIGHT`` above the strike point, at the control rate), for the rows' nails
    (:func:`reference_start_poses`), with the joint velocities of the clips played ``time_scale``
    times slower; the hammer pitched as ``env_cfg.start_pose_pitch``."""
    dt = env_cfg.control_dt
    frames, head_velocity, pitch_rate = [], [], []
    for clip in clips:
        f = clip_features(clip, dt)
        frames.append(f)
        head_velocity.append(np.gradient(f[:, HEAD_POSITION], dt, axis=0) / time_scale)
        pitch_rate.append(np.gradient(np.unwrap(tool_pitch(f[:, TOOL_AXIS])), dt) / time_scale)
    frames, head_velocity, pitch_rate = (np.concatenate(x) for x in (frames, head_velocity, pitch_rate))
    keep = np.flatnonzero(frames[:, HEAD_POSITION.stop - 1] >= MIN_HEAD_HEIGHT)[::FRAME_STRIDE]
    if env_cfg.start_pose_pitch == "level":  # the hammer face down, not turning: the head's path only
        pitch, pitch_rate = np.zeros(len(frames)), np.zeros(len(frames))
    else:
        pitch = tool_pitch(frames[:, TOOL_AXIS])
    return reference_start_poses(model, frames[keep, HEAD_POSITION], pitch[keep], rows, nails,
                                 head_velocity[keep], pitch_rate[keep], frame, home)
