"""From image keypoints (px) to a reference clip (m, robot frame): smoothing, cropping, resampling to
the clip rate in real time, direct mapping.

Direct mapping (SPEC section 1): one similarity transform for all 8 keypoints of a clip.

* Origin: the person's hip (median over the clip) goes to the robot's arm pivot, Gen3 joint 2,
  ``(0, 0, 0.2848)`` m. In the clip convention the ``hip`` role *is* the pivot (the features and
  the authors' ``ang_HipElb_*`` columns use hip -> elbow as the upper arm); the person's shoulder
  keeps its place relative to the hip, so the clip keeps the person's true body geometry.
* Scale: the person's upper arm (shoulder -> elbow, median length over frames, px) becomes the
  Gen3's joint 2 -> joint 4 length, 0.4208 m.
* Axes: the image plane is the strike plane. Image x -> robot x (forward), image y (down) ->
  robot z (up), robot y = 0. A person facing left (tool head mostly left of the shoulder) is
  mirrored so that the strike goes toward +x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmamp.errors import UserError
from hmamp.motion.clip import ELBOW, FUNCTION, HIP, MIN_FRAMES, SHOULDER, Clip

GEN3_UPPER_ARM = 0.21038 + 0.21038  # m, joint 2 -> joint 4 (Kinova Gen3 7-DoF)
GEN3_PIVOT_HEIGHT = 0.15643 + 0.12838  # m, joint 2 above the robot base


def smooth(points: np.ndarray, window: int = 7, order: int = 3) -> np.ndarray:
    """Savitzky–Golay smoothing along time (axis 0); ``window`` frames, shrunk to fit short clips."""
    from scipy.signal import savgol_filter  # heavy (~0.6 s): this module loads at `hmamp --help`

    x = np.asarray(points, dtype=np.float64)
    w = min(window, x.shape[0] if x.shape[0] % 2 else x.shape[0] - 1)
    if w <= order:
        return x.copy()
    return savgol_filter(x, w, order, axis=0, mode="interp")


def point_speed(path: np.ndarray, fps: float) -> np.ndarray:
    """``(T,)`` speed of a ``(T, D)`` path, units per second (central differences)."""
    return np.linalg.norm(np.gradient(np.asarray(path, dtype=np.float64), axis=0), axis=-1) * fps


def action_span(speed: np.ndarray, fraction: float = 0.1, pad: int = 3) -> tuple[int, int]:
    """``[start, stop)`` frames from the first to the last frame faster than ``fraction`` of the
    peak speed, widened by ``pad`` frames each side: the still lead-in and tail are dropped."""
    speed = np.asarray(speed)
    moving = np.flatnonzero(speed > fraction * float(speed.max()))
    if speed.max() <= 0 or moving.size == 0:
        return 0, len(speed)
    return max(0, int(moving[0]) - pad), min(len(speed), int(moving[-1]) + 1 + pad)


@dataclass
class DirectMapping:
    """``robot = pivot + scale * (sx * (u - u0), 0, -(v - v0))`` for image points ``(u, v)`` px."""

    scale: float  # m per px
    origin_px: np.ndarray  # (2,) image point that goes to the pivot (the person's median hip)
    mirrored: bool  # person faces left: image x is flipped
    pivot: np.ndarray  # (3,) m, robot frame

    def apply(self, points_px: np.ndarray) -> np.ndarray:
        """``(..., 2)`` px -> ``(..., 3)`` m in the robot frame (y = 0)."""
        d = np.asarray(points_px, dtype=np.float64) - self.origin_px
        out = np.zeros(d.shape[:-1] + (3,))
        out[..., 0] = (-1.0 if self.mirrored else 1.0) * self.scale * d[..., 0]
        out[..., 2] = -self.scale * d[..., 1]
        return out + self.pivot

    def as_dict(self) -> dict:
        return {"scale_m_per_px": self.scale, "origin_px": self.origin_px.tolist(),
                "mirrored": self.mirrored, "pivot_m": self.pivot.tolist()}


def direct_mapping(keypoints_px: np.ndarray, upper_arm_m: float = GEN3_UPPER_ARM,
                   pivot_height_m: float = GEN3_PIVOT_HEIGHT, where: str = "") -> DirectMapping:
    """The mapping for a clip's ``(T, 8, 2)`` image keypoints (``clip.ROLES`` order)."""
    kp = np.asarray(keypoints_px, dtype=np.float64)
    upper_px = float(np.median(np.linalg.norm(kp[:, ELBOW] - kp[:, SHOULDER], axis=-1)))
    if not upper_px > 1.0:
        raise UserError(f"the upper arm (shoulder -> elbow) is {upper_px:.2g} px long: shoulder and elbow "
                        "points coincide", where)
    mirrored = bool(np.median(kp[:, FUNCTION, 0] - kp[:, SHOULDER, 0]) < 0)
    return DirectMapping(upper_arm_m / upper_px, np.median(kp[:, HIP], axis=0), mirrored,
                         np.array([0.0, 0.0, pivot_height_m]))


CLIP_FPS = 60.0  # Hz, the rate clips are written at (the published clips: FrameDuration 0.017 s)
SMOOTH_S = 7 / 60  # s, the smoothing window (7 frames at 60 fps)


def smoothing_window(fps: float, seconds: float = SMOOTH_S) -> int:
    """Odd number of frames that spans ``seconds`` at ``fps``."""
    return 2 * int(round(seconds * fps / 2 - 0.5)) + 1


def resample(points: np.ndarray, fps: float, clip_fps: float) -> np.ndarray:
    """``(T, ...)`` samples at ``fps`` -> the same span of real time at ``clip_fps`` (cubic spline)."""
    from scipy.interpolate import make_interp_spline  # heavy, as in smooth

    if abs(fps - clip_fps) < 1e-9 or len(points) < 4:
        return np.asarray(points, dtype=np.float64)
    t = np.arange(len(points)) / fps
    n = int(np.floor(t[-1] * clip_fps + 1e-6)) + 1
    return make_interp_spline(t, points, k=3, axis=0)(np.arange(n) / clip_fps)


def retarget(keypoints_px: np.ndarray, fps: float, name: str, image_size: tuple[int, int] = (0, 0),
             smooth_s: float = SMOOTH_S, crop: bool | tuple[int, int] = True, weight: float = 1.0,
             clip_fps: float | None = CLIP_FPS, where: str = "") -> tuple[Clip, dict]:
    """Smooth, crop, resample to ``clip_fps`` (None: keep ``fps``), map to the robot frame.

    ``keypoints_px (T, 8, 2)`` in ``clip.ROLES`` order, no gaps, ``fps`` the true capture rate.
    ``crop``: ``[start, stop)`` frames to keep, True (by the tool head's speed) or False (all).
    Returns the clip (real time: ``FrameDuration`` is ``1 / clip_fps``) and a summary.
    """
    kp = smooth(keypoints_px, smoothing_window(fps, smooth_s))
    if crop is True:
        start, stop = action_span(point_speed(kp[:, FUNCTION], fps), pad=int(round(0.05 * fps)))
    elif crop is False:
        start, stop = 0, len(kp)
    else:
        start, stop = crop
    rate = clip_fps or fps
    kp = resample(kp[start:stop], fps, rate)
    if len(kp) < MIN_FRAMES:
        raise UserError(f"the action is only {len(kp)} frames long at {rate:g} fps; a clip needs {MIN_FRAMES}", where)
    mapping = direct_mapping(kp, where=where)
    clip = Clip(name=name, frame_duration=1.0 / rate, keypoints=mapping.apply(kp), weight=weight,
                image_size=image_size)
    return clip, {"crop": [start, stop], "mapping": mapping.as_dict(), "clip_fps": rate}
