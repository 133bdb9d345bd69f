"""The world: MJCF scene, batched MuJoCo HammerEnv, Gymnasium wrapper, rendering.

``import hmamp`` registers the Gymnasium id ``hmamp/Hammer-v0`` (:mod:`hmamp.sim.gym_env`).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede the mujoco import

from hmamp.sim.env import EnvConfig, HammerEnv, KEYPOINT_ROLES, OBS_LAYOUT

__all__ = ["EnvConfig", "HammerEnv", "KEYPOINT_ROLES", "OBS_LAYOUT"]
