"""Reference windows for the AMP discriminator, sampled from human clips at the control rate.

Each clip is resampled to the control period ``dt`` by linear interpolation of its keypoint
positions; features are recomputed from the resampled positions (angles are never interpolated).
All clips' features lie in one flat tensor; every valid window (``history + 1`` consecutive frames
of one clip) is gathered from it once, so sampling is index arithmetic: pick a clip by
``MotionWeight``, a window uniformly among the clip's windows, copy those rows.
"""

from __future__ import annotations

import numpy as np
import torch

from hmamp.errors import UserError
from hmamp.motion.clip import FUNCTION, Clip
from hmamp.motion.features import FEATURE_DIM, amp_features


def resample_positions(keypoints: np.ndarray, frame_duration: float, dt: float) -> np.ndarray:
    """``(T, ...)`` positions at ``frame_duration`` spacing -> ``(N, ...)`` at ``dt`` spacing.

    Samples lie at ``0, dt, 2 dt, ...`` up to the last frame's time ``(T - 1) * frame_duration``.
    """
    t_end = (keypoints.shape[0] - 1) * frame_duration
    n = int(np.floor(t_end / dt + 1e-9)) + 1
    pos = np.arange(n) * dt / frame_duration  # fractional source frame
    lo = np.minimum(np.floor(pos).astype(np.int64), keypoints.shape[0] - 2)
    w = (pos - lo).reshape((n,) + (1,) * (keypoints.ndim - 1))
    return (1.0 - w) * keypoints[lo] + w * keypoints[lo + 1]


def clip_features(clip: Clip, dt: float) -> np.ndarray:
    """``(N, FEATURE_DIM)`` features of ``clip`` resampled to ``dt``, in the clip's strike plane."""
    kp = resample_positions(clip.feature_keypoints(), clip.frame_duration, dt)
    target = clip.keypoints[clip.strike_frame(), FUNCTION]  # the head at the strike: the clip's "nail"
    return amp_features(kp, target)


class MotionDataset:
    """Windows of ``history + 1`` consecutive feature frames from reference clips, as torch tensors."""

    def __init__(self, clips: list[Clip], dt: float = 0.02, history: int = 5, device: str = "cpu") -> None:
        if not clips:
            raise UserError("no motion clips given", "--motions")
        if dt <= 0:
            raise UserError(f"dt must be positive, got {dt}", "MotionDataset")
        if history < 1:
            raise UserError(f"history must be >= 1, got {history}", "MotionDataset")
        self.dt = float(dt)
        self.history = int(history)
        self.window = self.history + 1
        self.feature_dim = FEATURE_DIM
        self.device = torch.device(device)
        self.names = [c.name for c in clips]
        self.frames: list[np.ndarray] = [clip_features(c, self.dt) for c in clips]

        for clip, f in zip(clips, self.frames):
            if f.shape[0] < self.window:
                raise UserError(
                    f"clip has {f.shape[0]} frames after resampling to {self.dt:g} s, "
                    f"shorter than a window of {self.window} frames (history {self.history})", clip.name)
        weights = np.array([c.weight for c in clips], dtype=np.float64)
        if not np.isfinite(weights).all() or (weights < 0).any() or weights.sum() <= 0:
            raise UserError("MotionWeight must be >= 0 with at least one clip above 0", ", ".join(self.names))

        lengths = np.array([f.shape[0] for f in self.frames])
        self.num_starts = lengths - self.window + 1  # valid window starts per clip
        frame_offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        starts = np.concatenate([o + np.arange(k) for o, k in zip(frame_offsets, self.num_starts)])
        self.flat = torch.as_tensor(np.concatenate(self.frames), dtype=torch.float32, device=self.device)
        steps = torch.arange(self.window, device=self.device)
        # Every valid window, gathered once: sampling copies whole rows (faster than per-frame gathers).
        # Stored 2-D (num_windows, window * FEATURE_DIM): index_select on rows of a 2-D tensor is
        # ~8x faster on CPU than on a 3-D one.
        windows = self.flat[torch.as_tensor(starts, device=self.device)[:, None] + steps]
        self._window_rows = windows.reshape(len(starts), -1).contiguous()
        window_offsets = np.concatenate([[0], np.cumsum(self.num_starts)[:-1]])
        self._window_offsets = torch.as_tensor(window_offsets, dtype=torch.int64, device=self.device)
        self._num_starts = torch.as_tensor(self.num_starts, dtype=torch.int64, device=self.device)
        cdf = np.cumsum(weights / weights.sum())
        cdf[-1] = 1.0
        self._cdf = torch.as_tensor(cdf, dtype=torch.float64, device=self.device)
        self.weights = weights

    @property
    def num_clips(self) -> int:
        return len(self.frames)

    @property
    def windows(self) -> torch.Tensor:
        """``(num_windows, history + 1, FEATURE_DIM)``: every valid window, clip by clip."""
        return self._window_rows.view(-1, self.window, self.feature_dim)

    @property
    def num_windows(self) -> int:
        return int(self.num_starts.sum())

    def sample_clip_ids(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``(n,)`` clip indices drawn with probability proportional to ``MotionWeight``."""
        u = torch.rand(n, generator=generator, device=self.device, dtype=torch.float64)
        # right=True: u == cdf[i] of a clip before a zero-weight one goes past the zero-weight clip.
        ids = torch.searchsorted(self._cdf, u, right=True)
        return ids.clamp_(max=self.num_clips - 1)

    def sample(self, n: int, generator: torch.Generator | None = None, pad: torch.Tensor | None = None) -> torch.Tensor:
        """``(n, history + 1, FEATURE_DIM)`` float32 windows; s = ``[:, :-1]``, s' = ``[:, 1:]``.

        ``pad`` (n,) int: in window i the first ``pad[i]`` frames are replaced by frame ``pad[i]``,
        as an episode's first windows are padded with its first frame (:func:`pad_windows`).
        """
        clip = self.sample_clip_ids(n, generator)
        u = torch.rand(n, generator=generator, device=self.device)
        starts = self._num_starts[clip]
        within = torch.minimum((u * starts).long(), starts - 1)
        rows = self._window_rows.index_select(0, self._window_offsets[clip] + within)
        windows = rows.view(n, self.window, self.feature_dim)
        return windows if pad is None else pad_windows(windows, pad)


def pad_windows(windows: torch.Tensor, pad: torch.Tensor) -> torch.Tensor:
    """Windows (n, W, F) with their first ``pad[i]`` frames (n,) replaced by frame ``pad[i]``
    (0 leaves a window as it is; ``W - 1`` repeats its last frame)."""
    n, w, f = windows.shape
    steps = torch.arange(w, device=windows.device)
    index = torch.maximum(steps[None, :], pad.to(windows.device).clamp(0, w - 1)[:, None])
    return windows.gather(1, index[..., None].expand(n, w, f))
