"""Gymnasium forms of :class:`.env.WallNailEnv` (id ``hmamp/WallNail-v0``): the hammer task's, on the wall."""

from __future__ import annotations

from hmamp.tasks.hammer.gym_env import HammerGymEnv, HammerVectorEnv
from hmamp.tasks.wall_nail.env import WallNailEnv


class WallNailGymEnv(HammerGymEnv):
    """One wall-nail environment (options ``{"placement": (y, z)}`` fix the nail)."""

    ENV = WallNailEnv


class WallNailVectorEnv(HammerVectorEnv):
    ENV = WallNailEnv
