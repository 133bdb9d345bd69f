"""Reward options: the strike's time budget, the distance potential, near-nail starts."""

import numpy as np

from hmamp.sim.env import EnvConfig, HammerEnv, NAIL_HEAD_Z


def make_env(**kw):
    cfg = EnvConfig(num_envs=4, threads=1, randomize=False, obs_noise=False, **kw)
    env = HammerEnv(cfg, seed=0)
    env.reset(nail_xy=np.array([[0.6, 0.0], [0.5, 0.1], [0.7, -0.15], [0.55, 0.18]]))
    return env


def test_potential_distance_reward_telescopes():
    """Summed over a trajectory, w_d * (gamma * phi(s') - phi(s)) equals the discounted telescoping sum."""
    gamma = 0.9
    env = make_env(distance_reward="potential", reward_gamma=gamma, w_distance=2.0)
    rng = np.random.default_rng(0)
    phi0 = 1.0 - np.tanh(np.linalg.norm(env.keypoints()[:, 6] - env.targets(), axis=1))
    total = np.zeros(4)
    for t in range(20):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, (4, 7)))
        assert not (term | trunc).any()
        total += gamma**t * info["reward_terms"]["distance"]
    phi_t = 1.0 - np.tanh(np.linalg.norm(info["keypoints"][:, 6] - info["target"], axis=1))
    np.testing.assert_allclose(total, 2.0 * (gamma**20 * phi_t - phi0), rtol=1e-4, atol=1e-5)


def test_dense_distance_reward_is_spec_formula():
    env = make_env()
    _, _, _, _, info = env.step(np.zeros((4, 7)))
    d = np.linalg.norm(info["keypoints"][:, 6] - info["target"], axis=1)
    np.testing.assert_allclose(info["reward_terms"]["distance"], 1.0 - np.tanh(d), rtol=1e-5)


def test_near_nail_start_puts_head_above_nail():
    env = make_env(start_near_nail=1.0, start_height=(0.05, 0.2))
    offset = env.keypoints()[:, 6] - env.targets()
    assert (np.linalg.norm(offset[:, :2], axis=1) < 0.04).all()  # m: the table's grid spacing
    assert ((offset[:, 2] > 0.03) & (offset[:, 2] < 0.22)).all()
    assert np.isclose(env.targets()[:, 2], NAIL_HEAD_Z, atol=1e-3).all()
