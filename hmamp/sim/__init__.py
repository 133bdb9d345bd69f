"""The arm and its tool in a scene: the MJCF, the batched MuJoCo ``ArmEnv`` (action mapping,
rate-limited reference, servo, physics backends), the observation layout, rendering. No task: a
nail, a reward or an end of an episode belong to :mod:`hmamp.tasks`.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede the mujoco import
