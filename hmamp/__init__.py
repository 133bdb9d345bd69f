"""HMAMP: human-style tool use for robot arms from Adversarial Motion Priors."""

__version__ = "0.1.0"

import os as _os

# MuJoCo picks its OpenGL backend on first import: offscreen EGL unless the user chose one.
_os.environ.setdefault("MUJOCO_GL", "egl")
