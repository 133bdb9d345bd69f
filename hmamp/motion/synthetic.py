"""The built-in synthetic hammering clip (``hmamp/data/synthetic_hammering.json``).

A planar (x-z, y = 0) arm in the robot frame: a fixed hip pivot, upper arm, forearm and a rigid
hand + hammer. The clip starts at a ready pose with the hammer face on the strike point, winds up
along a minimum-jerk profile (forearm raised, wrist cocked, hammer pointing up and back, head
~0.5 m above the strike point), then strikes down fast and reaches the strike point still moving.
Segment lengths, hand geometry and the two key poses are the means of the five published human
clips (``datasets/hammer_motions``), so the synthetic clip resembles them; it contains no data of
theirs. Regenerate with ``hmamp motion synth --out hmamp/data/synthetic_hammering.json``.
"""

from __future__ import annotations

import numpy as np

from hmamp.motion.clip import ELBOW, FUNCTION, GRASP, HANDLE, HIP, MID, ROLES, SHOULDER, WRIST, Clip

NAME = "SYNTHETIC_HAMMERING_1"
FRAME_DURATION = 0.017  # s, as the published clips
NUM_FRAMES = 42  # 0.714 s
TOP_FRAME = 23  # end of the wind-up

HIP_XZ = (0.155, 0.416)  # m, the arm pivot
SHOULDER_XZ = (0.141, 0.761)  # m, carried along (unused by the features)
UPPER_ARM = 0.169  # m, hip -> elbow
FOREARM = 0.1835  # m, elbow -> wrist
# Hand + hammer points relative to the wrist, in the tool frame (u along handle -> mid, n = u
# rotated +90 deg in the x-z plane), m: grasp, handle, mid, head (striking face).
HAND_POINTS_UN = ((0.0343, -0.0336), (0.0835, -0.0337), (0.1512, -0.0337), (0.1495, -0.0618))
# Absolute directions (rad from +x toward +z) of upper arm, forearm and tool axis.
READY_POSE = (1.547, -0.683, -0.269)
TOP_POSE = (1.411, 0.692, 1.904)
STRIKE_END_SPEED = 1.2  # d(progress)/d(normalised time) at impact: the strike ends still moving


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Progress 0 -> 1 for tau in [0, 1] with zero velocity and acceleration at both ends."""
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def strike_profile(tau: np.ndarray, end_speed: float = STRIKE_END_SPEED) -> np.ndarray:
    """Quintic progress 0 -> 1: starts at rest, ends with speed ``end_speed`` and no acceleration."""
    # s = a t^3 + b t^4 + c t^5 with s(1) = 1, s'(1) = end_speed, s''(1) = 0.
    a, b, c = np.linalg.solve([[1, 1, 1], [3, 4, 5], [6, 12, 20]], [1.0, end_speed, 0.0])
    return a * tau**3 + b * tau**4 + c * tau**5


def arm_keypoints(angles: np.ndarray) -> np.ndarray:
    """``(T, 3)`` absolute segment directions (rad) -> ``(T, 8, 3)`` keypoints in ROLES order, m."""
    t = angles.shape[0]
    xz = np.zeros((t, len(ROLES), 2))
    xz[:, HIP] = HIP_XZ
    xz[:, SHOULDER] = SHOULDER_XZ
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=-1)  # (T, 3, 2)
    xz[:, ELBOW] = xz[:, HIP] + UPPER_ARM * dirs[:, 0]
    xz[:, WRIST] = xz[:, ELBOW] + FOREARM * dirs[:, 1]
    u = dirs[:, 2]
    n = np.stack([-u[:, 1], u[:, 0]], axis=-1)
    for role, (du, dn) in zip((GRASP, HANDLE, MID, FUNCTION), HAND_POINTS_UN):
        xz[:, role] = xz[:, WRIST] + du * u + dn * n
    kp = np.zeros((t, len(ROLES), 3))
    kp[..., 0] = xz[..., 0]
    kp[..., 2] = xz[..., 1]
    return kp


def synthetic_clip(num_frames: int = NUM_FRAMES, frame_duration: float = FRAME_DURATION,
                   top_frame: int = TOP_FRAME) -> Clip:
    """The synthetic hammering clip: wind-up frames ``0..top_frame``, strike to the last frame."""
    if not 1 <= top_frame < num_frames - 1:
        raise ValueError("top_frame must lie strictly inside the clip")
    ready, top = np.asarray(READY_POSE), np.asarray(TOP_POSE)
    frame = np.arange(num_frames)
    up = minimum_jerk(np.clip(frame / top_frame, 0.0, 1.0))
    down = strike_profile(np.clip((frame - top_frame) / (num_frames - 1 - top_frame), 0.0, 1.0))
    progress = np.where(frame <= top_frame, up, 1.0 - down)
    angles = ready + progress[:, None] * (top - ready)
    return Clip(name=NAME, frame_duration=frame_duration, keypoints=arm_keypoints(angles), weight=1.0,
                image_size=(0, 0), base="world based")
