"""Reference state initialisation from the motion clips: start poses along the human swing."""

from __future__ import annotations

import numpy as np

from hmamp.motion.clip import reference_clips
from hmamp.motion.dataset import clip_features
from hmamp.sim.env import NAIL_HEAD_Z, EnvConfig
from hmamp.sim.start_poses import StartPoses, reference_start_poses, tool_pitch

MIN_HEAD_HEIGHT = 0.05  # m above the nail: lower frames would start on (or in) the nail
FRAME_STRIDE = 2  # every other 50 Hz frame: neighbours differ by millimetres
NUM_RADII = 6  # nail distances in the table


def motion_start_poses(model, env_cfg: EnvConfig, motions: list[str], time_scale: float = 1.0,
                       upswing_height: float = 0.0) -> StartPoses:
    """The arm's poses for the clips' frames (head >= ``MIN_HEAD_HEIGHT`` above the strike point,
    at the control rate), for nails across ``env_cfg``'s nail region, with the joint velocities of
    the clips played ``time_scale`` times slower (``AMPConfig.time_scale``); the clips from
    ``upswing_height`` on (``AMPConfig.upswing_height``); the hammer pitched as ``env_cfg.start_pose_pitch``."""
    dt = env_cfg.control_dt
    frames, head_velocity, pitch_rate = [], [], []
    for clip in reference_clips(motions, upswing_height):
        f = clip_features(clip, dt)
        frames.append(f)
        head_velocity.append(np.gradient(f[:, 14:17], dt, axis=0) / time_scale)
        pitch_rate.append(np.gradient(np.unwrap(tool_pitch(f[:, 6:9])), dt) / time_scale)
    frames, head_velocity, pitch_rate = (np.concatenate(x) for x in (frames, head_velocity, pitch_rate))
    keep = np.flatnonzero(frames[:, 16] >= MIN_HEAD_HEIGHT)[::FRAME_STRIDE]
    x_lo, x_hi = env_cfg.nail_x
    y_far = max(abs(env_cfg.nail_y[0]), abs(env_cfg.nail_y[1]))
    y_near = 0.0 if env_cfg.nail_y[0] <= 0.0 <= env_cfg.nail_y[1] else min(abs(env_cfg.nail_y[0]), abs(env_cfg.nail_y[1]))
    radii = np.linspace(np.hypot(x_lo, y_near), np.hypot(x_hi, y_far), NUM_RADII)
    if env_cfg.start_pose_pitch == "level":  # the hammer face down, not turning: the head's path only
        pitch, pitch_rate = np.zeros(len(frames)), np.zeros(len(frames))
    else:
        pitch = tool_pitch(frames[:, 6:9])
    return reference_start_poses(model, frames[keep, 14:17], pitch[keep], radii, NAIL_HEAD_Z,
                                 head_velocity[keep], pitch_rate[keep])
