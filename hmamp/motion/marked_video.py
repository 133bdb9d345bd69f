"""A test bed that looks like real footage: a marked hammer swung at human speed, filmed from the side.

The arm and the swing are :mod:`hmamp.motion.synthetic_video`'s (still, wind-up, strike, still),
but timed in seconds so that the hammer head moves as a person's does: about 6 m/s at its fastest
(a real hammer: 3-7 m/s), and for its rise as fast as in the published clips (3.2 m/s over 0.53 m
there, 8.2 m/s over 1.23 m here, both in the clips' robot scale). Printed ArUco markers are textures on the handle and
on the head (each on a white paper square); the tool points themselves carry no marks. A frame is
filmed as a camera would: the mean of sub-frame renders over the shutter time (motion blur), a
lighting change (the scene darkens through the video), sensor noise, and a hand over one marker
for a few frames. The ground truth is each keypoint at the middle of the frame's exposure.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from hmamp.motion.clip import ROLES
from hmamp.motion.markers import DEFAULT_DICT, marker_image
from hmamp.motion.synthetic_video import ArmGeometry, Style, keypoint_paths, render_frame
from hmamp.motion.video import video_writer

HUMAN_UPPER_ARM_M = 0.30  # m: sets the test bed's image scale (the drawn upper arm is 58 px at 240 px high)
SWING_S = 1.0  # s, the whole video: still 10 %, wind-up 40 %, strike 35 %, still 15 %
WINDUP_START, STRIKE = 0.10, 0.85  # fractions of SWING_S (synthetic_video.joint_angles' phases)
MARKER_SIDE = 0.3  # marker side, fraction of the grasp -> mid length
PLAIN = Style(tool_points=False, supersample=2)  # 2x: a quarter of the 4x cost, corners still sub-pixel
SS = PLAIN.supersample


@dataclass(frozen=True)
class Filming:
    """How the swing is filmed."""

    fps: float = 240.0  # true capture rate (the container may say otherwise: ``container_fps``)
    shutter_s: float = 1 / 480  # s the shutter stays open each frame
    size: tuple[int, int] = (480, 360)  # (width, height) px
    sub_frames: int = 3  # renders averaged over the shutter time (1 = no motion blur)
    noise: float = 2.0  # sensor noise, standard deviation in grey levels
    light_change: float = 0.3  # the scene darkens by this fraction from the first frame to the last
    # a hand over markers: (marker indices, start as a fraction of the video, frames)
    hide: tuple[tuple[int, ...], float, int] | None = ((0,), 0.55, 3)
    container_fps: float | None = None  # the rate written into the file (None: fps); phones write 30
    capture_tag: bool = False  # also write the true rate as Android does (com.android.capture.fps)
    seed: int = 0


@dataclass
class MarkedVideo:
    """A rendered marked-tool video and its ground truth."""

    path: Path
    filming: Filming
    keypoints: np.ndarray  # (T, 8, 2) px, ROLES order, at the middle of each frame's exposure
    hidden: np.ndarray  # (T, n_markers) bool: the marker is covered by the hand
    dict_name: str
    ids: tuple[int, ...]
    px_per_m: float  # image scale of the scene (at the person's depth)
    times: np.ndarray = field(default=None)  # (T,) s

    @property
    def fps(self) -> float:
        return self.filming.fps

    @property
    def num_frames(self) -> int:
        return int(self.keypoints.shape[0])

    @property
    def swing_s(self) -> float:
        """Real duration of the swing, wind-up start to strike, s."""
        return (STRIKE - WINDUP_START) * SWING_S

    def tool_angle(self) -> np.ndarray:
        """``(T,)`` image angle of the tool axis (grasp -> mid), rad."""
        d = self.keypoints[:, 6] - self.keypoints[:, 4]
        return np.arctan2(d[:, 1], d[:, 0])

    def max_head_speed(self) -> float:
        """Fastest head (function point) motion, px per frame."""
        return float(np.linalg.norm(np.diff(self.keypoints[:, 7], axis=0), axis=-1).max())


def marker_quads(kp: np.ndarray) -> list[np.ndarray]:
    """Corners ``(4, 2)`` px (top-left, top-right, bottom-right, bottom-left) of the handle's and
    the head's marker for the keypoints ``kp (8, 2)``; the marker's top edge runs along the tool."""
    grasp, mid, fn = kp[4], kp[6], kp[7]
    axis = mid - grasp
    length = float(np.linalg.norm(axis))
    u = axis / length
    v = np.array([-u[1], u[0]])
    side = MARKER_SIDE * length
    centres = (grasp + 0.45 * axis, (mid + fn) / 2)
    unit = np.array([(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)])
    return [c + side * (unit[:, :1] * u + unit[:, 1:] * v) for c in centres]


def _paste(big: np.ndarray, texture: np.ndarray, quad: np.ndarray, margin: float) -> None:
    """Warp ``texture`` (square, grey) onto the SS x larger image so that its inner square (``margin`` of its
    side in from each edge) lands on ``quad`` (output px); blended at the edges (anti-aliased)."""
    n = texture.shape[0]
    lo, hi = n * margin - 0.5, n * (1 - margin) - 0.5  # the inner square's corners, pixel-centre coords
    src = np.float32([(lo, lo), (hi, lo), (hi, hi)])
    dst = (quad[:3] * SS + (SS - 1) / 2).astype(np.float32)
    m = cv2.getAffineTransform(src, dst)
    outer = cv2.transform(np.float32([[(-0.5, -0.5), (n - 0.5, -0.5), (n - 0.5, n - 0.5), (-0.5, n - 0.5)]]), m)[0]
    x0, y0 = np.maximum(np.floor(outer.min(0)).astype(int) - 1, 0)
    x1, y1 = np.minimum(np.ceil(outer.max(0)).astype(int) + 2, [big.shape[1], big.shape[0]])
    if x1 <= x0 or y1 <= y0:
        return
    m[:, 2] -= (x0, y0)
    size = (int(x1 - x0), int(y1 - y0))
    tex = cv2.warpAffine(texture.astype(np.float32), m, size, flags=cv2.INTER_LINEAR, borderValue=0)
    mask = cv2.warpAffine(np.ones_like(texture, np.float32), m, size, flags=cv2.INTER_LINEAR, borderValue=0)
    roi = big[y0:y1, x0:x1].astype(np.float32)
    big[y0:y1, x0:x1] = (roi * (1 - mask[..., None]) + tex[..., None] * mask[..., None]).round().astype(np.uint8)


def render_marked_frame(kp: np.ndarray, size: tuple[int, int], textures: list[np.ndarray],
                        covered: tuple[int, ...] = (), quads: list[np.ndarray] | None = None) -> np.ndarray:
    """The ``SS`` x larger BGR image (uint8) of the arm at ``kp (8, 2)`` px with the markers on the
    tool (at ``quads``, default :func:`marker_quads`); the markers with an index in ``covered`` are
    under a hand."""
    big = render_frame(kp, size, None, PLAIN, big=True)
    quads = marker_quads(kp) if quads is None else quads
    for tex, quad in zip(textures, quads):
        _paste(big, tex, quad, margin=1 / 8)
    for i in covered:
        q = quads[i] * SS
        centre, r = q.mean(0), 0.85 * np.linalg.norm(q[0] - q[2])
        cv2.circle(big, tuple(int(c) for c in centre), int(r), (120, 150, 190), -1, cv2.LINE_AA)
    return big


def marker_textures(dict_name: str, ids: tuple[int, ...], cell: int = 12) -> list[np.ndarray]:
    """The markers on white paper: 8 cells a side, the marker's 6 and a white cell around them."""
    return [cv2.copyMakeBorder(marker_image(dict_name, i, 6 * cell), cell, cell, cell, cell,
                               cv2.BORDER_CONSTANT, value=245) for i in ids]


def render_marked_video(path: str | Path, filming: Filming = Filming(), dict_name: str = DEFAULT_DICT,
                        ids: tuple[int, int] = (0, 1), geometry: ArmGeometry | None = None) -> MarkedVideo:
    """Film the marked swing (``SWING_S`` seconds) to ``path`` (MP4) and return the ground truth."""
    f = filming
    w, h = f.size
    n = int(round(SWING_S * f.fps))
    times = np.arange(n) / f.fps
    k = max(1, int(f.sub_frames))
    offsets = ((np.arange(k) + 0.5) / k - 0.5) * f.shutter_s if k > 1 else np.zeros(1)
    sub_t = np.clip(times[:, None] + offsets[None, :], 0.0, SWING_S)
    truth = keypoint_paths(2, f.size, geometry=geometry, times=times / SWING_S)
    sub = keypoint_paths(2, f.size, geometry=geometry, times=sub_t.ravel() / SWING_S).reshape(n, k, len(ROLES), 2)
    textures = marker_textures(dict_name, ids)
    hidden = np.zeros((n, len(ids)), bool)
    if f.hide is not None:
        which, start, count = f.hide
        first = int(round(start * n))
        hidden[first:first + count, list(which)] = True
    rng = np.random.default_rng(f.seed)
    tags = {"com.android.capture.fps": f"{f.fps:.6f}"} if f.capture_tag else None
    with video_writer(path, f.size, f.container_fps or f.fps, tags) as send:
        for t in range(n):
            covered = tuple(np.flatnonzero(hidden[t]).tolist())
            still = np.ptp(sub[t], axis=0).max() < 1e-6  # every sub-frame the same render
            img = np.zeros((h, w, 3), np.float32)
            for j in range(1 if still else k):  # shrunk one by one: the mean of the shrunk is the shrunk mean
                big = render_marked_frame(sub[t, j], f.size, textures, covered).astype(np.float32)
                img += cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
            img /= 1 if still else k
            img *= 1.0 - f.light_change * t / max(n - 1, 1)
            img += f.noise * rng.standard_normal(img.shape, dtype=np.float32)
            send(np.clip(img, 0, 255).round().astype(np.uint8))
    px_per_m = 58.0 * h / 240.0 / HUMAN_UPPER_ARM_M
    return MarkedVideo(Path(path), f, truth, hidden, dict_name, tuple(ids), px_per_m, times)
