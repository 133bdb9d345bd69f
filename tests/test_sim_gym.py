"""Gymnasium forms: check_env, registration, vector env."""

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import hmamp  # noqa: F401  (registers hmamp/Hammer-v0)
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks.hammer.gym_env import HammerGymEnv, HammerVectorEnv


def test_check_env_passes():
    env = HammerGymEnv()
    check_env(env, skip_render_check=True)
    env.close()


def test_registered_id():
    env = gym.make("hmamp/Hammer-v0")
    obs, _ = env.reset(seed=1)
    assert obs.shape == env.observation_space.shape
    obs, r, term, trunc, info = env.step(env.action_space.sample() * 0)
    assert np.isfinite(r) and "success" in info
    env.close()


def test_vector_env():
    venv = HammerVectorEnv(EnvConfig(num_envs=3, threads=1))
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, venv.single_observation_space.shape[0])
    obs, r, term, trunc, info = venv.step(np.zeros((3, 7), np.float32))
    assert r.shape == (3,) and venv.action_space.shape == (3, 7)
    venv.close()
