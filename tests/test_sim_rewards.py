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


def test_after_the_beat_a_knock_is_worth_the_same_wherever_it_lands():
    from hmamp.tasks.hammer import rewards

    cfg = EnvConfig(strike_after_steps=75, after_beat="knock", reward_gamma=0.99)
    steps = np.arange(76, 153)
    worth_at_beat = rewards.ended_by_blows_pays(cfg, steps) * 0.99 ** (steps - 75.0)
    np.testing.assert_allclose(worth_at_beat, rewards.rest_of_episode(cfg, np.array(75)))
    np.testing.assert_array_equal(rewards.own_step_pays(cfg, np.array([1, 75, 76, 152])), [1, 1, 0, 0])
    today = EnvConfig(strike_after_steps=75)  # "steps": an earlier knock forgoes more steps, and is paid them
    assert (np.diff(rewards.ended_by_blows_pays(today, steps) * 0.99 ** (steps - 75.0)) < 0).all()
    assert (rewards.own_step_pays(today, steps) == 1).all()


def test_after_the_beat_a_step_without_a_knock_pays_no_goal_terms():
    env = make_env(strike_after_steps=2, after_beat="knock", w_aim=1.0)
    paid = []
    for _ in range(4):
        _, reward, _, _, info = env.step(np.zeros((4, 7)))
        assert not info["knock"].any()
        paid.append(reward)
    assert (paid[0] > 0).all() and (paid[1] > 0).all()
    assert (paid[2] == 0).all() and (paid[3] == 0).all()


def test_after_beat_knock_needs_a_beat():
    import pytest

    from hmamp.errors import UserError
    from hmamp.sim.env_config import check_config

    with pytest.raises(UserError, match="needs a beat"):
        check_config(EnvConfig(after_beat="knock"))
    with pytest.raises(UserError, match="env.after_beat"):
        check_config(EnvConfig(after_beat="later"))
