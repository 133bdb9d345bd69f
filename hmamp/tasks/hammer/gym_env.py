"""Gymnasium forms of :class:`HammerEnv`: ``HammerGymEnv`` (one env, id ``hmamp/Hammer-v0``)
and ``HammerVectorEnv`` (a ``gymnasium.vector.VectorEnv`` over the batched env)."""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import batch_space

from hmamp.sim.env_config import EnvConfig

from hmamp.tasks.hammer.env import HammerEnv
from hmamp.sim.render import frame


def _spaces(env: HammerEnv) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    obs = gym.spaces.Box(-np.inf, np.inf, (env.obs_dim,), np.float32)
    clip = env.cfg.action_clip
    act = gym.spaces.Box(-clip, clip, (env.action_dim,), np.float32)
    return obs, act


class HammerGymEnv(gym.Env):
    """One hammering environment. ``render_mode="rgb_array"`` renders the side camera."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    ENV = HammerEnv  # the batched env it wraps (a task's subclass here gives that task's id)

    def __init__(self, cfg: EnvConfig | None = None, render_mode: str | None = None, **overrides: Any) -> None:
        cfg = dataclasses.replace(cfg or EnvConfig(), num_envs=1, threads=1, **overrides)
        self.env = self.ENV(cfg)
        self.observation_space, self.action_space = _spaces(self.env)
        self.render_mode = render_mode
        self._renderer = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        nail = None if not options or "placement" not in options else np.asarray(options["placement"], np.float64).reshape(1, 2)
        if seed is None and self.np_random is not None:
            seed = int(self.np_random.integers(2**31))
        obs = self.env.reset(seed=seed, placement=nail)
        return obs[0], {}

    def step(self, action):
        obs, rew, term, trunc, info = self.env.step(np.asarray(action, np.float32).reshape(1, -1))
        out = {"success": bool(info["success"][0]), "failure": bool(info["failure"][0]),
               "reward_terms": {k: float(v[0]) for k, v in info["reward_terms"].items()}}
        if term[0] or trunc[0]:
            out["final_observation"] = obs[0]  # the env already auto-reset
        return obs[0], float(rew[0]), bool(term[0]), bool(trunc[0]), out

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        img, self._renderer = frame(self.env, 0, self._renderer)
        return img

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        self.env.close()


class HammerVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` hammering envs stepped together (auto-reset inside, same step as HammerEnv)."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}

    ENV = HammerEnv

    def __init__(self, cfg: EnvConfig | None = None, seed: int = 0) -> None:
        self.env = self.ENV(cfg or EnvConfig(), seed=seed)
        self.num_envs = self.env.num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.env)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        nail = None if not options else options.get("placement")
        return self.env.reset(seed=seed, placement=nail), {}

    def step(self, actions):
        obs, rew, term, trunc, info = self.env.step(actions)
        return obs, rew, term, trunc, info

    def close_extras(self, **kwargs: Any) -> None:
        self.env.close()
