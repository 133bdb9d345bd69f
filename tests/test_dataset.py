"""MotionDataset: resampling, window shapes and contents, MotionWeight, refusals."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from hmamp.errors import UserError
from hmamp.motion.clip import Clip, load_clips
from hmamp.motion.dataset import MotionDataset, clip_features, pad_windows, resample_positions
from hmamp.motion.features import FEATURE_DIM, amp_features
from hmamp.motion.synthetic import synthetic_clip

from conftest import PUBLISHED_CLIPS as PUBLISHED  # noqa: E402


def _clip(name: str, weight: float, offset: float) -> Clip:
    c = synthetic_clip()
    # Different arm angles per clip so their windows can be told apart by the features.
    kp = c.keypoints.copy()
    kp[:, 2, 0] += offset
    return replace(c, name=name, weight=weight, keypoints=kp)


def test_resample_is_linear_in_positions():
    t = np.arange(5) * 0.017
    kp = np.stack([t, 2 * t, t**2], axis=-1)[:, None, :]  # (5, 1, 3)
    out = resample_positions(kp, 0.017, 0.02)
    assert out.shape == (4, 1, 3)  # 0, .02, .04, .06 <= 4 * .017 = .068
    ts = np.arange(4) * 0.02
    np.testing.assert_allclose(out[:, 0, 0], ts, atol=1e-12)
    np.testing.assert_allclose(out[:, 0, 1], 2 * ts, atol=1e-12)
    expected_sq = np.interp(ts, t, t**2)
    np.testing.assert_allclose(out[:, 0, 2], expected_sq, atol=1e-12)
    # An exact multiple keeps the last frame.
    np.testing.assert_allclose(resample_positions(kp, 0.02, 0.02), kp)


def test_features_are_recomputed_from_resampled_positions():
    clip = synthetic_clip()
    ds = MotionDataset([clip], dt=0.02, history=5)
    frames = ds.frames[0]
    n = int(np.floor((clip.num_frames - 1) * clip.frame_duration / 0.02 + 1e-9)) + 1
    assert frames.shape == (n, FEATURE_DIM) and frames.dtype == np.float32
    kp = resample_positions(clip.feature_keypoints(), clip.frame_duration, 0.02)
    strike = clip.keypoints[clip.strike_frame(), -1]  # the clip's "nail": the head at the strike
    np.testing.assert_allclose(frames, amp_features(kp, strike), atol=1e-6)
    # Unit vectors stay unit vectors (interpolating features would shorten them mid-swing).
    np.testing.assert_allclose(np.linalg.norm(frames[:, 3:6], axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(frames[0], amp_features(clip.feature_keypoints()[0], strike), atol=1e-6)


def test_windows_are_consecutive_frames_of_one_clip():
    clips = [_clip("A", 1.0, 0.0), _clip("B", 1.0, 0.05)]  # scaling alone would not change the features
    ds = MotionDataset(clips, history=5)
    assert (ds.feature_dim, ds.history, ds.window) == (FEATURE_DIM, 5, 6)
    batch = ds.sample(4096, torch.Generator().manual_seed(0))
    assert batch.shape == (4096, 6, FEATURE_DIM) and batch.dtype == torch.float32
    all_windows = {
        tuple(np.round(f[s : s + 6].ravel(), 6)) for f in ds.frames for s in range(f.shape[0] - 5)
    }
    assert ds.num_windows == len(all_windows) == sum(f.shape[0] - 5 for f in ds.frames)
    seen = {tuple(np.round(w.numpy().ravel(), 6)) for w in batch}
    assert seen <= all_windows
    assert len(seen) == len(all_windows)  # 4096 draws hit every one of the ~60 windows


def test_seeded_sampling_repeats():
    ds = MotionDataset([synthetic_clip()])
    a = ds.sample(100, torch.Generator().manual_seed(7))
    b = ds.sample(100, torch.Generator().manual_seed(7))
    torch.testing.assert_close(a, b)


def test_weights_are_honoured_and_zero_weight_never_sampled():
    clips = [_clip("A", 0.5, 0.0), _clip("ZERO", 0.0, 0.03), _clip("C", 1.5, 0.06)]
    ds = MotionDataset(clips)
    gen = torch.Generator().manual_seed(1)
    ids = ds.sample_clip_ids(200_000, gen)
    counts = torch.bincount(ids, minlength=3).numpy()
    assert counts[1] == 0
    assert counts[2] / counts.sum() == pytest.approx(0.75, abs=0.005)
    # Through sample(): which clip each window came from, by its first frame.
    batch = ds.sample(20_000, gen).numpy()
    owner = np.full(len(batch), -1)
    for i, f in enumerate(ds.frames):
        match = (np.abs(batch[:, None, 0, :] - f[None, :, :]).max(-1) < 1e-7).any(1)
        owner[match] = i
    assert (owner >= 0).all() and not (owner == 1).any()
    assert (owner == 2).mean() == pytest.approx(0.75, abs=0.02)


def test_all_zero_weights_refused():
    with pytest.raises(UserError, match="MotionWeight"):
        MotionDataset([replace(synthetic_clip(), weight=0.0)])


def test_too_short_clip_refused_with_name_and_length():
    short = replace(synthetic_clip(), name="TINY", keypoints=synthetic_clip().keypoints[:6])  # 0.085 s
    with pytest.raises(UserError) as e:
        MotionDataset([synthetic_clip(), short], dt=0.02, history=5)
    assert e.value.where == "TINY" and "5 frames after resampling" in e.value.what
    MotionDataset([short], dt=0.02, history=3)  # a shorter history fits


def test_published_clips_dataset():
    if not PUBLISHED.is_dir():
        pytest.skip(f"published clips not found at {PUBLISHED}")
    ds = MotionDataset(load_clips([PUBLISHED]), dt=0.02, history=5)
    assert ds.num_clips == 5 and all(34 <= f.shape[0] <= 36 for f in ds.frames)
    batch = ds.sample(1000)
    assert torch.isfinite(batch).all()
    np.testing.assert_allclose(ds.frames[0], clip_features(load_clips([PUBLISHED])[0], 0.02))


def test_pad_windows_repeats_the_first_kept_frame():
    w = torch.arange(2 * 4 * 3, dtype=torch.float32).reshape(2, 4, 3)
    out = pad_windows(w, torch.tensor([0, 2]))
    assert torch.equal(out[0], w[0])  # pad 0: unchanged
    assert torch.equal(out[1, :3], w[1, 2:3].expand(3, 3)) and torch.equal(out[1, 3], w[1, 3])
    ds = MotionDataset([synthetic_clip()], dt=0.02, history=5)
    pad = torch.tensor([0, 1, 4, 5])
    batch = ds.sample(4, torch.Generator().manual_seed(0), pad=pad)
    for x, k in zip(batch, pad.tolist()):
        assert torch.equal(x[: k + 1], x[k : k + 1].expand(k + 1, -1))
        if k < 5:
            assert not torch.equal(x[k], x[k + 1])  # the frames after the padding are the clip's
