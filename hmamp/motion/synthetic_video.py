"""Test videos the project renders itself: a person seen from the side swinging a hammer.

OpenCV drawing of a planar jointed arm (shoulder fixed, upper arm, forearm, a hammer held in the
hand) over a plain background; every keypoint carries a bullseye marker (rotation-invariant, so a
translation-only Lucas–Kanade tracker can follow it while the segments turn). The 2-D keypoint
paths are known exactly (sub-pixel: frames are drawn 4x larger and shrunk with area averaging), so
tracking and retargeting can be scored against ground truth. Optional occlusion frames draw a flat
panel over the hammer head.

:class:`Style` makes the videos that defeat a naive tracker, like a real marker video does:
identical black-and-white checker markers (they turn with their segment, so the patch changes),
extra look-alike markers between the tracked ones, lines drawn through the markers, and motion
blur (each frame the mean of sub-frames spread over the exposure).

The swing follows the published clips: rest with the head on the nail, wind-up (elbow flexes, the
wrist cocks the hammer upright), strike back to the rest pose; still frames before and after.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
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
                 strike_end: float = 0.85, times: np.ndarray | None = None) -> np.ndarray:
    """``(T, 3)`` joint angles, rad: still, wind-up, strike, still (phases as fractions of T).

    ``times``: frame indices (fractional allowed) to evaluate instead of ``0 .. num_frames-1``.
    """
    u = np.linspace(0.0, 1.0, num_frames) if times is None else np.asarray(times, float) / (num_frames - 1)
    up = min_jerk((u - still) / (windup_end - still))
    down = min_jerk((u - windup_end) / (strike_end - windup_end))
    deg = REST + (WINDUP - REST) * (up - down)[:, None]
    return np.radians(deg)


def keypoint_paths(num_frames: int, size: tuple[int, int] = (320, 240), facing: str = "right",
                   geometry: ArmGeometry | None = None, times: np.ndarray | None = None) -> np.ndarray:
    """Ground-truth ``(T, 8, 2)`` image positions (px, x right, y down) in ``clip.ROLES`` order
    (``T = len(times)`` where ``times`` is given)."""
    g = geometry or ArmGeometry()
    s = size[1] / 240.0
    ang = joint_angles(num_frames, times=times)
    num_frames = len(ang)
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


@dataclass(frozen=True)
class Style:
    """How the video is drawn. The default is the easy video (bullseyes, sharp frames)."""

    markers: str = "bullseye"  # or "checker": identical 2x2 checkers that turn with their segment
    lines: bool = False  # thin dark lines from marker to marker, drawn through them
    extra_markers: bool = False  # look-alike markers between wrist-elbow and handle-mid (not tracked)
    blur: int = 1  # sub-frames averaged per frame (1 = no motion blur)
    exposure: float = 0.6  # frame intervals the shutter stays open (with blur > 1)
    tool_points: bool = True  # draw a marker on each tool point (False: a plain tool, marked otherwise)
    supersample: int = SUPERSAMPLE  # drawn this many times larger, then shrunk (anti-aliasing)

    def __post_init__(self) -> None:
        if self.markers not in ("bullseye", "checker"):
            raise ValueError(f"markers must be 'bullseye' or 'checker', got {self.markers!r}")


# What defeated the tracker before the rigid check: with 36 frames at 30 fps the hammer head moves
# up to 32 px a frame; a 1/100 s shutter (exposure 0.3 frame) smears it over ~10 px.
HARD = Style(markers="checker", lines=True, extra_markers=True, blur=6, exposure=0.3)
HARD_VIDEO = dict(num_frames=36, fps=30.0, style=HARD, occlude=(13, 14))


@dataclass
class SyntheticVideo:
    """A rendered test video and its ground truth."""

    path: Path
    fps: float
    size: tuple[int, int]  # (width, height) px
    keypoints: np.ndarray  # (T, 8, 2) px, ROLES order, at the middle of each frame's exposure
    occluded: np.ndarray  # (T, 8) bool: the point's marker touches the occluding panel
    occlusion_frames: tuple[int, ...] = field(default_factory=tuple)

    @property
    def num_frames(self) -> int:
        return int(self.keypoints.shape[0])

    def max_speed(self, roles: slice = slice(4, 8)) -> float:
        """Fastest frame-to-frame motion of the ``roles`` points, px per frame."""
        return float(np.linalg.norm(np.diff(self.keypoints[:, roles], axis=0), axis=-1).max())


def _pt(p: np.ndarray, ss: int = SUPERSAMPLE) -> tuple[int, int]:
    """Output px -> 4x-image drawing coordinates (4 fractional bits, shift=4). Pixel centres line
    up: output pixel j averages 4x pixels 4j..4j+3, whose centre is 4j + 1.5."""
    q = np.round((np.asarray(p) * ss + (ss - 1) / 2) * 16).astype(int)
    return int(q[0]), int(q[1])


def _draw_marker(img: np.ndarray, p: np.ndarray, ss: int = SUPERSAMPLE) -> None:
    """A bullseye on a white halo: a window of 2 * MARKER_RADIUS + 1 px sees only the marker."""
    for frac, colour in ((1.4, 250), (1.0, 15), (0.7, 250), (0.4, 15)):
        r = int(round(MARKER_RADIUS * frac * ss * 16))
        cv2.circle(img, _pt(p, ss), r, (colour,) * 3, -1, cv2.LINE_AA, 4)


def _draw_checker(img: np.ndarray, p: np.ndarray, direction: np.ndarray, ss: int = SUPERSAMPLE) -> None:
    """A 2x2 black-and-white checker (side 2 * MARKER_RADIUS) on a white square, turned to ``direction``."""
    u = direction / max(np.linalg.norm(direction), 1e-9)
    v = np.array([-u[1], u[0]])

    def quad(a: float, b: float, c: float, d: float) -> np.ndarray:
        corners = [p + MARKER_RADIUS * (x * u + y * v) for x, y in ((a, c), (b, c), (b, d), (a, d))]
        return np.array([_pt(q, ss) for q in corners], np.int32)

    cv2.fillConvexPoly(img, quad(-1.3, 1.3, -1.3, 1.3), (245, 245, 245), cv2.LINE_AA, 4)
    cv2.fillConvexPoly(img, quad(0, 1, 0, 1), (15, 15, 15), cv2.LINE_AA, 4)
    cv2.fillConvexPoly(img, quad(-1, 0, -1, 0), (15, 15, 15), cv2.LINE_AA, 4)


def _line(img: np.ndarray, a: np.ndarray, b: np.ndarray, colour: tuple[int, int, int], width: float,
          ss: int = SUPERSAMPLE) -> None:
    cv2.line(img, _pt(a, ss), _pt(b, ss), colour, max(1, int(width * ss)), cv2.LINE_AA, 4)


def _markers(kp: np.ndarray, extra: bool) -> list[tuple[np.ndarray, np.ndarray]]:
    """(position, direction of its segment) of every marker drawn, tracked ones first."""
    hip, sh, el, wr, gr, ha, mid, fn = kp
    axis = mid - gr
    out = [(hip, sh - hip), (sh, el - sh), (el, wr - el), (wr, wr - el)] + [(q, axis) for q in (gr, ha, mid, fn)]
    if extra:
        out += [((el + wr) / 2, wr - el), ((ha + mid) / 2, axis)]
    return out


@lru_cache(maxsize=4)
def _wall(h: int, w: int) -> np.ndarray:
    """The plain wall behind the person: no texture for the tracker to latch onto (cached: filling
    a 3-channel image costs more than copying one)."""
    img = np.empty((h, w, 3), np.uint8)
    img[:] = (196, 202, 205)
    img.flags.writeable = False
    return img


def render_frame(kp: np.ndarray, size: tuple[int, int], occluder: tuple[np.ndarray, np.ndarray] | None = None,
                 style: Style = Style(), big: bool = False) -> np.ndarray:
    """One BGR uint8 frame of the arm at keypoints ``kp (8, 2)`` px (``big``: the 4x image)."""
    w, h = size
    ss = style.supersample
    big_img = _wall(h * ss, w * ss).copy()
    hip, sh, el, wr, gr, ha, mid, fn = kp
    s = h / 240.0
    neck = sh + np.array([0.0, -14.0 * s])
    cv2.circle(big_img, _pt(neck + np.array([0.0, -20.0 * s]), ss), int(16 * s * ss * 16), (150, 170, 200), -1, cv2.LINE_AA, 4)
    _line(big_img, sh, hip, (90, 110, 150), 26 * s, ss)  # torso
    _line(big_img, el, sh, (130, 150, 190), 11 * s, ss)
    _line(big_img, wr, el, (130, 150, 190), 10 * s, ss)
    _line(big_img, gr, mid, (40, 70, 110), 4 * s, ss)  # handle
    head_dir = (fn - mid) / max(np.linalg.norm(fn - mid), 1e-9)
    _line(big_img, mid - head_dir * 8 * s, fn, (90, 90, 90), 8 * s, ss)  # head
    for k, (p, d) in enumerate(_markers(kp, style.extra_markers)):
        if not style.tool_points and 4 <= k < 8:
            continue
        if style.markers == "checker":
            _draw_checker(big_img, p, d, ss)
        else:
            _draw_marker(big_img, p, ss)
    if style.lines:
        for a, b in zip(kp[:-1], kp[1:]):
            _line(big_img, a, b, (30, 30, 30), 1.0, ss)
    if occluder is not None:
        lo, hi = occluder
        cv2.rectangle(big_img, _pt(lo, ss), _pt(hi, ss), (120, 125, 130), -1, cv2.LINE_AA, 4)
    return big_img if big else cv2.resize(big_img, (w, h), interpolation=cv2.INTER_AREA)


def render_video(path: str | Path, *, size: tuple[int, int] = (320, 240), num_frames: int = 48,
                 fps: float = 60.0, facing: str = "right", occlude: tuple[int, ...] | range = (),
                 geometry: ArmGeometry | None = None, style: Style = Style()) -> SyntheticVideo:
    """Render the hammering arm to ``path`` (MP4) and return the ground truth.

    ``occlude``: frame indices where a flat panel hides the hammer head (mid and function points).
    With ``style.blur > 1`` each frame averages sub-frames spread over ``style.exposure`` frame
    intervals centred on the frame's time (the ground truth is the centre).
    """
    kp = keypoint_paths(num_frames, size, facing, geometry)
    k = max(1, int(style.blur))
    offsets = (np.arange(k) + 0.5) / k - 0.5 if k > 1 else np.zeros(1)
    times = np.clip(np.arange(num_frames)[:, None] + style.exposure * offsets[None, :], 0, num_frames - 1)
    sub = keypoint_paths(num_frames, size, facing, geometry, times=times.ravel()).reshape(num_frames, k, len(ROLES), 2)
    occ = np.zeros((num_frames, len(ROLES)), bool)
    pad = MARKER_RADIUS + 3.0
    occ_frames = tuple(sorted(int(i) for i in occlude if 0 <= i < num_frames))
    w, h = size
    with video_writer(path, size, fps) as send:
        for t in range(num_frames):
            panel = None
            if t in occ_frames:
                head = sub[t, :, 6:8].reshape(-1, 2)
                panel = (head.min(0) - pad, head.max(0) + pad)
                inside = np.all((kp[t] >= panel[0] - MARKER_RADIUS) & (kp[t] <= panel[1] + MARKER_RADIUS), axis=1)
                occ[t] = inside
            if k == 1:
                send(render_frame(kp[t], size, panel, style))
                continue
            acc = np.zeros((h * style.supersample, w * style.supersample, 3), np.float32)
            for j in range(k):
                acc += render_frame(sub[t, j], size, panel, style, big=True)
            send(cv2.resize(acc / k, (w, h), interpolation=cv2.INTER_AREA).round().astype(np.uint8))
    return SyntheticVideo(Path(path), fps, size, kp, occ, occ_frames)
