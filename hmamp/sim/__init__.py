"""The world: MJCF scene, batched MuJoCo HammerEnv, Gymnasium wrapper, rendering.

Importing this package registers the Gymnasium id ``hmamp/Hammer-v0``.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede the mujoco import

from hmamp.sim.env import EnvConfig, HammerEnv, KEYPOINT_ROLES, OBS_LAYOUT

try:
    from hmamp.sim.gym_env import register as _register

    _register()
except ImportError:  # gymnasium missing: the batched env still works
    pass

__all__ = ["EnvConfig", "HammerEnv", "KEYPOINT_ROLES", "OBS_LAYOUT"]
