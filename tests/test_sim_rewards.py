"""Reward terms: the distance term and the strike's time budget."""

import numpy as np

from hmamp.sim.env_config import EnvConfig

from hmamp.tasks.hammer.env import HammerEnv


def make_env(**kw):
    cfg = EnvConfig(num_envs=4, threads=1, randomize=False, obs_noise=False, **kw)
    env = HammerEnv(cfg, seed=0)
    env.reset(placement=np.array([[0.6, 0.0], [0.5, 0.1], [0.7, -0.15], [0.55, 0.18]]))
    return env


def test_dense_distance_reward_is_spec_formula():
    env = make_env()
    _, _, _, _, info = env.step(np.zeros((4, 7)))
    d = np.linalg.norm(info["keypoints"][:, 6] - info["target"], axis=1)
    np.testing.assert_allclose(info["reward_terms"]["distance"], 1.0 - np.tanh(d), rtol=1e-5)


def test_the_knock_budget_pays_a_knock_inside_it_undiscounted():
    env = make_env(force_budget_steps=3, reward_gamma=0.9)
    np.testing.assert_allclose(env.knock_budget(np.arange(6)), 0.9 ** -np.array([0, 1, 2, 3, 3, 3]))
    _, _, _, _, info = env.step(np.zeros((4, 7)))
    np.testing.assert_allclose(info["knock_budget"], 1.0)  # the first step's knock: no discount to undo
    assert (make_env().knock_budget(np.arange(5)) == 1.0).all()  # no budget: every knock is worth its own
