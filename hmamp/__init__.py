"""HMAMP: human-style tool use for robot arms from Adversarial Motion Priors.

``import hmamp`` registers the Gymnasium id ``hmamp/Hammer-v0``; the simulator itself is imported
only when the env is made.
"""

__version__ = "0.1.0"

import os as _os

# MuJoCo picks its OpenGL backend on first import: offscreen EGL unless the user chose one.
_os.environ.setdefault("MUJOCO_GL", "egl")

GYM_ID = "hmamp/Hammer-v0"

try:
    import gymnasium as _gym
except ImportError:  # gymnasium missing: the batched env still works
    pass
else:
    if GYM_ID not in _gym.registry:
        _gym.register(id=GYM_ID, entry_point="hmamp.sim.gym_env:HammerGymEnv", max_episode_steps=None)
