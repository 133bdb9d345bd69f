"""Reward terms: the distance term and the strike's time budget."""

import numpy as np

from hmamp.sim.env import EnvConfig, HammerEnv


def make_env(**kw):
    cfg = EnvConfig(num_envs=4, threads=1, randomize=False, obs_noise=False, **kw)
    env = HammerEnv(cfg, seed=0)
    env.reset(nail_xy=np.array([[0.6, 0.0], [0.5, 0.1], [0.7, -0.15], [0.55, 0.18]]))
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


def test_a_miss_on_the_block_keeps_the_distance_term_only_with_miss_keeps_distance():
    """The head comes straight down 3.5 cm beside the nail head, onto its block, after the beat."""
    from hmamp.motion.features import HEAD

    paid = {}
    for on in (False, True):
        env = HammerEnv(EnvConfig(num_envs=1, threads=1, randomize=False, obs_noise=False, action_mode="cartesian",
                                  strike_after_steps=2, miss_keeps_distance=on), seed=0)
        env.reset(nail_xy=np.array([[0.6, 0.0]]))
        head = env.keypoints()[0, HEAD]
        env.reset(nail_xy=np.array([[head[0] + 0.035, head[1]]]))
        for _ in range(100):
            _, _, terminated, _, info = env.step(np.array([[0.0, 0.0, -0.5, 0.0, 0.0, 0.0]], np.float32))
            if terminated[0]:
                break
        assert info["failure_contacts"]["block"][0] and not info["knock"][0]
        assert info["rest"][0] == 0.0  # the style's end payout is the knock's alone
        paid[on] = float(info["reward_terms"]["distance"][0])
    assert paid[False] < 1.0 < 30.0 < paid[True], paid
