"""The AMP feature function, one for human clips and robot states.

Per frame, from the positions of the 7 feature roles (``FEATURE_ROLES``), in the strike frame of
the point struck (:func:`strike_plane_rotation`): z along the nail's outward axis, x forward. For a
nail in a table it is the world yaw-rotated about z so that the target lies on +x from the pivot;
for a nail in a wall, x runs down the wall. The human clips strike a table nail.

====== ============================================================================
index  feature
====== ============================================================================
0:3    upper-arm direction, unit vector pivot -> elbow
3:6    forearm direction, unit vector elbow -> wrist
6:9    tool-axis direction, unit vector handle -> mid
9      elbow angle: angle between forearm and upper arm, rad (0 = straight arm)
10     wrist angle: angle between tool axis and forearm, rad (0 = tool along forearm)
11:14  tool-head offset direction, unit vector mid -> head (which way the face points)
14:17  head position relative to the target (the point struck), m: where the swing is
====== ============================================================================

The authors' clip columns are these numbers in another form: ``ang_HipElb_x = arccos(f[0]) / pi``,
``ang_HipElb_y = arccos(f[1]) / pi``, ``ang_HipElb_z = arccos(f[2]) / pi``,
``ang_ElbWrt_x = arccos(f[3]) / pi``, ``ang_ElbWrt_z = arccos(f[5]) / pi``,
``ang_hammer_x = arccos(f[6]) / pi``, ``ang_hammer_z = arccos(f[8]) / pi``,
``ang_elbWrt_hipElb = f[9] / pi`` and ``ang_hammerHandleMid_elbWrt = f[10] / pi``.
Only differences of positions enter, so the features do not depend on where the arm stands.
Columns 0:14 are directions and angles (scale-free); 14:17 place the head on its path to the
target, in metres, the one figure that tells a wind-up from a hammer pushed straight down
(a translated tool keeps every direction).
"""

from __future__ import annotations

import numpy as np

FEATURE_ROLES = ("pivot", "elbow", "wrist", "grasp", "handle", "mid", "head")
FEATURE_DIM = 17

PIVOT, ELBOW, WRIST, GRASP, HANDLE, MID, HEAD = range(len(FEATURE_ROLES))
# the feature columns of the table above, by name
UPPER_ARM, FOREARM, TOOL_AXIS = slice(0, 3), slice(3, 6), slice(6, 9)
ELBOW_ANGLE, WRIST_ANGLE = 9, 10
HEAD_OFFSET, HEAD_POSITION = slice(11, 14), slice(14, 17)
_EPS = 1e-9  # m: a segment shorter than this has no direction (its unit vector is 0)


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("...i,...i->...", v, v))


def unit(v: np.ndarray) -> np.ndarray:
    """``v / |v|`` over the last axis; a zero-length vector gives the zero vector."""
    return v / np.maximum(_norm(v), _EPS)[..., None]


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between vectors ``a`` and ``b`` (last axis), rad in [0, pi]; 0 where either is zero.

    ``atan2(|a x b|, a . b)`` stays accurate near 0 and pi where ``arccos`` does not.
    """
    a, b = np.broadcast_arrays(a, b)
    cross = a[..., [1, 2, 0]] * b[..., [2, 0, 1]] - a[..., [2, 0, 1]] * b[..., [1, 2, 0]]
    return np.arctan2(_norm(cross), np.einsum("...i,...i->...", a, b))


def _yaw_cos_sin(pivot: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of the yaw of ``target - pivot``; (1, 0) where the target is above the pivot."""
    d = np.asarray(target, dtype=np.float64)[..., :2] - pivot[..., :2]
    r = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
    ok = r > _EPS
    safe_r = np.where(ok, r, 1.0)
    return np.where(ok, d[..., 0] / safe_r, 1.0), np.where(ok, d[..., 1] / safe_r, 0.0)


def strike_plane_rotation(pivot: np.ndarray, target: np.ndarray | None, axis: np.ndarray | None = None) -> np.ndarray:
    """Rotation matrices ``R (..., 3, 3)`` that map world vectors into the strike frame.

    The frame's z is ``axis`` (3,) or (..., 3), the nail's outward axis in world coordinates (the
    way the head is drawn back from it); ``None`` is straight up, a nail in a horizontal surface.
    Its x is forward: down the struck surface, or, where the surface is within 30 degrees of
    horizontal (down is nearly the axis itself), away from the pivot. So for a table nail
    ``R @ (target - pivot)`` lies on +x (its y is 0, x >= 0), a yaw about z only; for a wall nail
    the wind-up rises (-x) and draws back from the wall (+z), and the hammer meets the nail with
    its head below the hand, as when driving a nail low on a wall. (Forward up the wall, the
    head above the hand, would pin the Gen3's joint 6 at its limit: docs/EXPERIMENTS.md.)
    ``target=None``, or a table target straight above/below the pivot, gives the identity.
    """
    pivot = np.asarray(pivot, dtype=np.float64)
    shape = pivot.shape[:-1]
    if target is None:
        return np.broadcast_to(np.eye(3), shape + (3, 3)).copy()
    if axis is not None:
        return _axis_frame(pivot, np.asarray(target, dtype=np.float64), np.asarray(axis, dtype=np.float64))
    c, s = _yaw_cos_sin(pivot, target)
    rot = np.zeros(np.broadcast_shapes(shape, c.shape) + (3, 3))
    rot[..., 0, 0] = c
    rot[..., 0, 1] = s
    rot[..., 1, 0] = -s
    rot[..., 1, 1] = c
    rot[..., 2, 2] = 1.0
    return rot



def level_surface(axis) -> bool:
    """Whether a nail with outward ``axis`` (3,) stands in a surface within 30 degrees of
    horizontal: its strike frame's forward is then away from the pivot (a yaw), not along the surface."""
    a = np.asarray(axis, np.float64)
    return bool(a[2] ** 2 >= 0.75 * float(a @ a))


def _axis_frame(pivot: np.ndarray, target: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """:func:`strike_plane_rotation` for a given outward ``axis``: rows (forward, axis x forward, axis)."""
    z = unit(np.broadcast_to(axis, np.broadcast_shapes(pivot.shape, target.shape, axis.shape)))
    down = np.array([0.0, 0.0, -1.0])
    along = down - np.einsum("...i,i->...", z, down)[..., None] * z  # down, in the surface
    away = target - pivot
    away = away - np.einsum("...i,...i->...", z, away)[..., None] * z  # away from the pivot, in it
    steep = _norm(along) > 0.5  # not a level_surface: tilted more than 30 degrees from horizontal
    x = unit(np.where(steep[..., None], along, away))
    world_x = np.array([1.0, 0.0, 0.0])  # a target over the pivot has no forward: world x, as the identity
    x = np.where((_norm(x) > 0.5)[..., None], x, unit(world_x - np.einsum("...i,i->...", z, world_x)[..., None] * z))
    return np.stack([x, np.cross(z, x), z], axis=-2)

def amp_features(keypoints: np.ndarray, target: np.ndarray | None = None, axis: np.ndarray | None = None) -> np.ndarray:
    """Discriminator features of each frame: ``(..., 7, 3)`` positions (m) -> ``(..., FEATURE_DIM)``.

    ``keypoints`` are in ``FEATURE_ROLES`` order, any leading batch shape (a clip ``(T, 7, 3)``,
    the robot ``(num_envs, 7, 3)``). ``target (..., 3)`` is the point struck (the nail head);
    ``None`` means the keypoints are already in the strike frame with the target at the
    origin. ``axis`` is the nail's outward axis (:func:`strike_plane_rotation`; ``None``: up).
    Returns float32.
    """
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.shape[-2:] != (len(FEATURE_ROLES), 3):
        raise ValueError(f"keypoints must have shape (..., {len(FEATURE_ROLES)}, 3), got {kp.shape}")
    upper = kp[..., ELBOW, :] - kp[..., PIVOT, :]
    fore = kp[..., WRIST, :] - kp[..., ELBOW, :]
    tool = kp[..., MID, :] - kp[..., HANDLE, :]
    head = kp[..., HEAD, :] - kp[..., MID, :]
    to_head = kp[..., HEAD, :] - (0.0 if target is None else np.asarray(target, dtype=np.float64))
    seg = np.stack(np.broadcast_arrays(upper, fore, tool, head, to_head), axis=-2)  # (..., 5, 3)
    if target is not None and axis is not None:
        rot = strike_plane_rotation(kp[..., PIVOT, :], target, axis)
        seg = np.einsum("...ij,...kj->...ki", rot, seg)
    elif target is not None:  # yaw about z, as strike_plane_rotation, without building matrices
        c, s = _yaw_cos_sin(kp[..., PIVOT, :], target)
        c, s = c[..., None], s[..., None]
        x, y = seg[..., 0].copy(), seg[..., 1].copy()
        seg = np.broadcast_to(seg, np.broadcast_shapes(seg.shape, c.shape + (3,))).copy()
        seg[..., 0] = c * x + s * y
        seg[..., 1] = c * y - s * x
    dirs = unit(seg[..., :4, :])
    batch = dirs.shape[:-2]
    out = np.empty(batch + (FEATURE_DIM,), dtype=np.float32)
    out[..., 0:9] = dirs[..., :3, :].reshape(batch + (9,))
    out[..., 9] = angle_between(dirs[..., 1, :], dirs[..., 0, :])
    out[..., 10] = angle_between(dirs[..., 2, :], dirs[..., 1, :])
    out[..., 11:14] = dirs[..., 3, :]
    out[..., 14:17] = seg[..., 4, :]
    return out
