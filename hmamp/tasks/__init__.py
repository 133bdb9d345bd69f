"""The tasks: what the arm is asked to do with its tool. Each is a folder (``hmamp/tasks/<name>/``)
holding what makes it that task: its objects' placement and resets, the end of an episode, its
reward terms (``rewards.py``), its blows or other facts the metrics read, its scripted strike.
The arm, its tool and the physics below it are :mod:`hmamp.sim`'s; the learner above it asks the
task for its reward and the way the style is paid (:mod:`hmamp.learn.style`).

:data:`TASKS` is the registry by name; ``import hmamp`` registers each task's Gymnasium id.
Entry points are strings, so that reading the registry imports no simulator.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from hmamp.errors import UserError


@dataclass(frozen=True)
class Task:
    """A registered task: its ``name`` (``--task``), Gymnasium id and entry points (``module:Class``)."""

    name: str
    gym_id: str
    gym_entry_point: str
    env_entry_point: str
    rewards_module: str


TASKS = {
    "hammer": Task("hammer", "hmamp/Hammer-v0", "hmamp.tasks.hammer.gym_env:HammerGymEnv",
                   "hmamp.tasks.hammer.env:HammerEnv", "hmamp.tasks.hammer.rewards"),
    "wall-nail": Task("wall-nail", "hmamp/WallNail-v0", "hmamp.tasks.wall_nail.gym_env:WallNailGymEnv",
                      "hmamp.tasks.wall_nail.env:WallNailEnv", "hmamp.tasks.hammer.rewards"),
}


def task(name: str) -> Task:
    """The registered task ``name``."""
    if name not in TASKS:
        raise UserError(f"unknown task {name!r}, choose from {', '.join(TASKS)}", "--task")
    return TASKS[name]


def env_class(name: str) -> type:
    """The env class of task ``name`` (imports its simulator)."""
    module, cls = task(name).env_entry_point.split(":")
    return getattr(importlib.import_module(module), cls)


def make_env(cfg, seed: int = 0, backend=None):
    """The env of the task ``cfg.task`` (:class:`hmamp.sim.env_config.EnvConfig`)."""
    return env_class(cfg.task)(cfg, seed=seed, backend=backend)
