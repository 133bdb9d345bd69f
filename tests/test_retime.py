"""Clips retimed to a head speed cap: the path kept, the fast parts slowed, the slow ones not."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hmamp.motion.clip import FUNCTION, Clip, ROLES
from hmamp.motion.retime import cap_head_speed


def swing(speeds, dt=1 / 60):
    """A clip whose head moves along x at ``speeds`` m/s, one frame interval each (other points still)."""
    x = np.concatenate([[0.0], np.cumsum(np.asarray(speeds) * dt)])
    kp = np.zeros((len(x), len(ROLES), 3))
    kp[:, FUNCTION, 0] = x
    return Clip("swing", dt, kp)


def head_speeds(clip):
    return np.linalg.norm(np.diff(clip.keypoints[:, FUNCTION], axis=0), axis=1) / clip.frame_duration


def test_fast_parts_play_at_the_cap_and_slow_parts_in_real_time():
    clip = swing([0.3] * 30 + [3.0] * 30)  # 0.5 s slow, then 0.5 s at 3 m/s
    out = cap_head_speed(clip, 0.6)
    # 0.5 s stays 0.5 s; 1.5 m at 0.6 m/s takes 2.5 s
    assert (out.num_frames - 1) * out.frame_duration == pytest.approx(3.0, abs=1e-9)
    v = head_speeds(out)
    assert v.max() <= 0.6 + 1e-6
    assert np.allclose(v[:25], 0.3, atol=0.02)  # the slow part untouched
    np.testing.assert_allclose(out.keypoints[[0, -1]], clip.keypoints[[0, -1]])  # same start, same strike


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0.05, 5.0), min_size=3, max_size=40), st.floats(0.2, 2.0))
def test_the_path_is_kept_and_the_speed_capped(speeds, cap):
    clip = swing(speeds)
    out = cap_head_speed(clip, cap)
    assert head_speeds(out).max() <= cap * 1.05  # the cap, within the frame rounding of the duration
    x_in, x_out = clip.keypoints[:, FUNCTION, 0], out.keypoints[:, FUNCTION, 0]
    assert x_out.min() >= x_in.min() - 1e-12 and x_out.max() <= x_in.max() + 1e-12
    assert np.all(np.diff(x_out) >= -1e-12)  # a monotone path stays monotone: nothing invented
    assert out.duration >= clip.duration - clip.frame_duration


def test_no_cap_is_the_clip_itself():
    clip = swing([1.0] * 5)
    assert cap_head_speed(clip, 0.0) is clip
