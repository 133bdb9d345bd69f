"""The deploy loop's observation and action mapping are the simulator's, number for number."""

from __future__ import annotations

import numpy as np
import pytest

from deploy_helpers import exported
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks.hammer.env import HammerEnv


@pytest.fixture(scope="module")
def meta(tmp_path_factory):
    return exported(tmp_path_factory)[1]


def test_encoder_observation_matches_the_env():
    from hmamp.sim.observation import EncoderObservation

    env = HammerEnv(EnvConfig(num_envs=3, threads=1, obs_noise=False, action_mode="cartesian"), seed=3)
    env.reset(seed=3)
    enc = EncoderObservation(env.model, env.default_qpos, env.cfg.episode_steps)
    rng = np.random.default_rng(0)
    for step in range(25):
        # MuJoCo computes sensors before a step's integration, so after env.step the head/ee
        # sensors are one 2 ms substep older than qpos; recompute them at the current state
        env.backend.forward(np.arange(3))
        obs = env._observe()
        nail = env.targets()
        q, qd = env.backend.qpos[:, :7].copy(), env.backend.qvel[:, :7].copy()
        for i in range(3):
            mine = enc(q[i], qd[i], nail[i], env._prev_action[i], int(env.episode_step[i]))
            np.testing.assert_allclose(mine, obs[i], atol=1e-6)
        env.step(rng.uniform(-1, 1, (3, 6)).astype(np.float32))


@pytest.mark.parametrize("mode", ["cartesian", "absolute"])
def test_action_map_matches_the_env(meta, mode):
    from hmamp.deploy.actions import ActionMap

    env = HammerEnv(EnvConfig(num_envs=2, threads=1, action_mode=mode), seed=1)
    env.reset(seed=1)
    side = {**meta, "action": {**meta["action"], "mode": mode}}
    amap = ActionMap(side, env.model)
    rng = np.random.default_rng(1)
    q_ref, v_ref = env._q_ref[0].copy(), env._v_ref[0].copy()
    compared = 0
    for _ in range(40):
        a = rng.uniform(-3, 3, (2, env.action_dim)).astype(np.float32)
        q_ref, v_ref = amap.step(a[0], q_ref, v_ref)
        env.step(a)
        if env.episode_step[0] == 0:
            break  # the env ended that episode (and reset)
        np.testing.assert_allclose(q_ref, env._q_ref[0], atol=1e-12)
        np.testing.assert_allclose(v_ref, env._v_ref[0], atol=1e-10)
        compared += 1
    assert compared >= 10
