"""Retiming a clip to a speed the arm can reach: each moment slowed only as much as it needs.

A person's hammer head moves at 0.4-3.4 m/s through a swing (the five published clips: about
2.3 m/s up, 0.4-0.7 m/s over the top, 3 m/s down); the Gen3 under its joint speed limits moves it
at about 0.5-0.8 m/s. Played uniformly ``time_scale`` times slower, the fast strokes come within
the arm's reach, but the slow top of the swing becomes a near-hover (0.1 m/s at 5x). Retimed
by :func:`cap_head_speed`, every frame interval lasts ``max(1, v / v_cap)`` times its
recorded time, ``v`` the head's speed over it: the fast parts play at ``v_cap``, the slow ones in
real time, and the path is unchanged.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hmamp.motion.clip import FUNCTION, Clip


def cap_head_speed(clip: Clip, speed_cap: float) -> Clip:
    """``clip`` retimed so that its tool head (the function point) never moves faster than
    ``speed_cap`` m/s, resampled by linear interpolation of the keypoint positions at about its
    own ``frame_duration`` (adjusted so that the first and last frames stay: the strike is the
    last). ``speed_cap <= 0`` returns it unchanged."""
    if speed_cap <= 0 or clip.num_frames < 2:
        return clip
    kp, dt = clip.keypoints, clip.frame_duration
    speed = np.linalg.norm(np.diff(kp[:, FUNCTION], axis=0), axis=1) / dt  # m/s per interval
    t = np.concatenate([[0.0], np.cumsum(dt * np.maximum(1.0, speed / speed_cap))])  # retimed frame times, s
    n = max(int(round(t[-1] / dt)), 1) + 1
    grid = np.linspace(0.0, t[-1], n)
    flat = kp.reshape(clip.num_frames, -1)
    out = np.stack([np.interp(grid, t, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return dataclasses.replace(clip, keypoints=out.reshape(n, *kp.shape[1:]), frame_duration=float(grid[1]))
