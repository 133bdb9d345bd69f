"""HMAMP: human-style tool use for robot arms from Adversarial Motion Priors.

``import hmamp`` registers each task's Gymnasium id (``hmamp/Hammer-v0``, :mod:`hmamp.tasks`); the simulator itself is imported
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
    from hmamp.tasks import TASKS as _TASKS

    for _task in _TASKS.values():
        if _task.gym_id not in _gym.registry:
            _gym.register(id=_task.gym_id, entry_point=_task.gym_entry_point, max_episode_steps=None)
