"""Test videos the project renders itself: a person seen from the side swinging a hammer.

OpenCV drawing of a planar jointed arm (shoulder fixed, upper arm, forearm, a hammer held in the
hand) over a plain background; every keypoint carries a bullseye marker (rotation-invariant, so a
translation-only Lucas–Kanade tracker can follow it while the segments turn). The 2-D keypoint
paths are known exactly (sub-pixel: frames are drawn 4x larger and shrunk with area averaging), so
tracking and retargeting can be scored against ground truth. Optional occlusion frames draw a flat
panel over the hammer head.

The swing follows the published clips: rest with the head on the nail, wind-up (elbow flexes, the
wrist cocks the hammer upright), strike back to the rest pose; still frames before and after.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from hmamp.motion.clip import ROLES
from hmamp.motion.video import video_writer

SUPERSAMPLE = 4  # draw at 4x, shrink with INTER_AREA: anti-aliased, sub-pixel exact markers
MARKER_RADIUS = 5.0  # px (at output size)

# Joint angles (deg) of the three poses: upper arm from the downward vertical (forward +),
# elbow flexion, hammer axis relative to the forearm (up +). Image y is down; angles are drawn
# in a y-up frame and flipped.
REST = np.array([12.0, 50.0, 22.0])
WINDUP = np.array([28.0, 120.0, 60.0])


def min_jerk(p: np.ndarray) -> np.ndarray:
    p = np.clip(p, 0.0, 1.0)
    return p**3 * (10.0 - 15.0 * p + 6.0 * p**2)


@dataclass
class ArmGeometry:
    """Segment lengths (px at 320x240; scaled with the frame height) and fixed body points."""

    shoulder: tuple[float, float] = (112.0, 78.0)
    hip: tuple[float, float] = (100.0, 182.0)
    upper_arm: float = 58.0
    forearm: float = 54.0
    wrist_to_grasp: float = 15.0
    grasp_to_handle: float = 22.0
    grasp_to_mid: float = 52.0
    mid_to_function: float = 15.0


def joint_angles(num_frames: int, still: float = 0.1, windup_end: float = 0.5,
                 strike_end: float = 0.85) -> np.ndarray:
    """``(T, 3)`` joint angles, rad: still, wind-up, strike, still (phases as fractions of T)."""
    u = np.linspace(0.0, 1.0, num_frames)
    up = min_jerk((u - still) / (windup_end - still))
    down = min_jerk((u - windup_end) / (strike_end - windup_end))
    deg = REST + (WINDUP - REST) * (up - down)[:, None]
    return np.radians(deg)


def keypoint_paths(num_frames: int, size: tuple[int, int] = (320, 240), facing: str = "right",
                   geometry: ArmGeometry | None = None) -> np.ndarray:
    """Ground-truth ``(T, 8, 2)`` image positions (px, x right, y down) in ``clip.ROLES`` order."""
    g = geometry or ArmGeometry()
    s = size[1] / 240.0
    ang = joint_angles(num_frames)
    sh = np.array(g.shoulder) * s
    hip = np.array(g.hip) * s
    # y-up directions, facing +x: upper arm points down at 0 and swings forward.
    a1 = -math.pi / 2 + ang[:, 0]
    a2 = a1 + ang[:, 1]
    a3 = a2 + ang[:, 2]
    d1 = np.stack([np.cos(a1), np.sin(a1)], -1)
    d2 = np.stack([np.cos(a2), np.sin(a2)], -1)
    d3 = np.stack([np.cos(a3), np.sin(a3)], -1)
    face = np.stack([d3[:, 1], -d3[:, 0]], -1)  # axis turned clockwise: the striking side
    up = np.zeros((num_frames, len(ROLES), 2))  # arm points relative to the shoulder, y up
    up[:, 2] = d1 * g.upper_arm * s
    up[:, 3] = up[:, 2] + d2 * g.forearm * s
    up[:, 4] = up[:, 3] + d2 * g.wrist_to_grasp * s
    up[:, 5] = up[:, 4] + d3 * g.grasp_to_handle * s
    up[:, 6] = up[:, 4] + d3 * g.grasp_to_mid * s
    up[:, 7] = up[:, 6] + face * g.mid_to_function * s
    img = np.empty_like(up)
    img[..., 0] = sh[0] + up[..., 0]
    img[..., 1] = sh[1] - up[..., 1]
    img[:, 0] = hip
    img[:, 1] = sh
    if facing == "left":
        img[..., 0] = size[0] - 1 - img[..., 0]
    elif facing != "right":
        raise ValueError(f"facing must be 'right' or 'left', got {facing!r}")
    return img


@dataclass
class SyntheticVideo:
    """A rendered test video and its ground truth."""

    path: Path
    fps: float
    size: tuple[int, int]  # (width, height) px
    keypoints: np.ndarray  # (T, 8, 2) px, ROLES order
    occluded: np.ndarray  # (T, 8) bool: the point's marker touches the occluding panel
    occlusion_frames: tuple[int, ...] = field(default_factory=tuple)

    @property
    def num_frames(self) -> int:
        return int(self.keypoints.shape[0])


def _pt(p: np.ndarray) -> tuple[int, int]:
    q = np.round(np.asarray(p) * SUPERSAMPLE * 16).astype(int)  # 4 fractional bits (shift=4)
    return int(q[0]), int(q[1])


def _draw_marker(img: np.ndarray, p: np.ndarray) -> None:
    """A bullseye on a white halo: a window of 2 * MARKER_RADIUS + 1 px sees only the marker."""
    for frac, colour in ((1.4, 250), (1.0, 15), (0.7, 250), (0.4, 15)):
        r = int(round(MARKER_RADIUS * frac * SUPERSAMPLE * 16))
        cv2.circle(img, _pt(p), r, (colour,) * 3, -1, cv2.LINE_AA, 4)


def _line(img: np.ndarray, a: np.ndarray, b: np.ndarray, colour: tuple[int, int, int], width: float) -> None:
    cv2.line(img, _pt(a), _pt(b), colour, max(1, int(width * SUPERSAMPLE)), cv2.LINE_AA, 4)


def render_frame(kp: np.ndarray, size: tuple[int, int], occluder: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """One BGR uint8 frame of the arm at keypoints ``kp (8, 2)`` px."""
    w, h = size
    big = np.empty((h * SUPERSAMPLE, w * SUPERSAMPLE, 3), np.uint8)
    big[:] = (196, 202, 205)  # plain wall: no texture for the tracker to latch onto
    hip, sh, el, wr, gr, ha, mid, fn = kp
    s = h / 240.0
    neck = sh + np.array([0.0, -14.0 * s])
    cv2.circle(big, _pt(neck + np.array([0.0, -20.0 * s])), int(16 * s * SUPERSAMPLE * 16), (150, 170, 200), -1, cv2.LINE_AA, 4)
    _line(big, sh, hip, (90, 110, 150), 26 * s)  # torso
    _line(big, el, sh, (130, 150, 190), 11 * s)
    _line(big, wr, el, (130, 150, 190), 10 * s)
    _line(big, gr, mid, (40, 70, 110), 4 * s)  # handle
    head_dir = (fn - mid) / max(np.linalg.norm(fn - mid), 1e-9)
    _line(big, mid - head_dir * 8 * s, fn, (90, 90, 90), 8 * s)  # head
    for p in kp:
        _draw_marker(big, p)
    if occluder is not None:
        lo, hi = occluder
        cv2.rectangle(big, _pt(lo), _pt(hi), (120, 125, 130), -1, cv2.LINE_AA, 4)
    return cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)


def render_video(path: str | Path, *, size: tuple[int, int] = (320, 240), num_frames: int = 48,
                 fps: float = 60.0, facing: str = "right", occlude: tuple[int, ...] | range = (),
                 geometry: ArmGeometry | None = None) -> SyntheticVideo:
    """Render the hammering arm to ``path`` (MP4) and return the ground truth.

    ``occlude``: frame indices where a flat panel hides the hammer head (mid and function points).
    """
    kp = keypoint_paths(num_frames, size, facing, geometry)
    occ = np.zeros((num_frames, len(ROLES)), bool)
    pad = MARKER_RADIUS + 3.0
    occ_frames = tuple(sorted(int(i) for i in occlude if 0 <= i < num_frames))
    with video_writer(path, size, fps) as send:
        for t in range(num_frames):
            panel = None
            if t in occ_frames:
                head = kp[t, 6:8]
                panel = (head.min(0) - pad, head.max(0) + pad)
                inside = np.all((kp[t] >= panel[0] - MARKER_RADIUS) & (kp[t] <= panel[1] + MARKER_RADIUS), axis=1)
                occ[t] = inside
            send(render_frame(kp[t], size, panel))
    return SyntheticVideo(Path(path), fps, size, kp, occ, occ_frames)
