"""Behaviour cloning (the opt-in accelerator): the clip tracker swings and knocks in the real sim, and the
actor fitted to it reproduces its actions."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from hmamp import config as config_io
from hmamp.errors import UserError
from hmamp.learn.cloning import ClipTracker, behaviour_clone, clip_head_paths, demonstrations
from hmamp.learn.presets import preset
from hmamp.learn.train import make_runner
from hmamp.motion.clip import reference_clips
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks.hammer.env import HammerEnv

TINY = ["env.num_envs=4", "num_steps_per_env=4", "ppo.num_learning_epochs=1", "ppo.num_mini_batches=2", "amp.batch_size=64",
        "amp.num_updates=1", "amp.replay_size=2000", "torch_threads=1", "num_iterations=2"]
CARTESIAN = ["env.action_mode=cartesian", "motion.upswing_height=0.275", "motion.time_scale=3"]


def tracker_env(n: int) -> tuple[HammerEnv, ClipTracker]:
    env = HammerEnv(EnvConfig(num_envs=n, action_mode="cartesian", obs_noise=False, randomize=False), seed=3)
    paths = clip_head_paths(reference_clips([], 0.275), env.cfg.control_dt / 3.0)  # the built-in clip, slowed 3x
    return env, ClipTracker(paths, n, env.cfg.control_dt)


def test_the_clip_tracker_winds_up_and_knocks_from_home():
    env, tracker = tracker_env(8)
    env.reset(seed=3)
    tracker.start(env, np.ones(8, bool), np.random.default_rng(0))
    start = env.keypoints()[:, 6, 2].copy()
    peak, knocked, alive = start.copy(), np.zeros(8, bool), np.ones(8, bool)
    for _ in range(env.cfg.episode_steps):
        _, _, terminated, truncated, info = env.step(tracker.actions(env))
        peak = np.where(alive, np.maximum(peak, info["signals"]["head_pos"][:, 2]), peak)
        knocked |= alive & info["success"]
        alive &= ~(terminated | truncated)
    assert knocked.all()
    assert (peak - start >= 0.15).all()  # the clip's wind-up: at least 0.15 m above the start


def test_behaviour_cloning_fits_the_actor_to_the_demonstrations():
    env, tracker = tracker_env(8)
    obs, actions, knocks = demonstrations(env, tracker, 8, seed=0)
    assert obs.shape == (len(actions), env.obs_dim) and actions.shape[1] == 6 and knocks == 1.0
    runner = make_runner(config_io.override(preset("quick"), TINY + CARTESIAN), progress=False)
    actor = runner.alg.actor
    x = TensorDict({"policy": torch.as_tensor(obs)}, batch_size=[len(obs)])
    y = torch.as_tensor(actions)
    with torch.no_grad():
        before = float(((actor(x) - y) ** 2).mean())
    behaviour_clone(actor, obs, actions, steps=300, learning_rate=1e-3)
    with torch.no_grad():
        after = float(((actor(x) - y) ** 2).mean())
    assert after < 0.05 * before


def test_a_warm_started_run_clones_once_and_logs_it():
    cfg = config_io.override(preset("quick"), TINY + CARTESIAN + ["bc.steps=20", "bc.episodes=4"])
    runner = make_runner(cfg, progress=False)
    first = runner.step()
    assert first["bc/demo_steps"] > 0 and np.isfinite(first["bc/loss"])
    assert "bc/loss" not in runner.step()  # the second iteration trains on


def test_the_warm_start_needs_cartesian_actions():
    with pytest.raises(UserError, match="bc.steps"):
        make_runner(config_io.override(preset("quick"), TINY + ["bc.steps=10"]), progress=False)


def test_after_the_warm_start_ppo_first_trains_the_critic_only():
    def params(module):
        return [p.detach().clone() for p in module.parameters()]

    cfg = config_io.override(preset("quick"), TINY + CARTESIAN + ["bc.steps=5", "bc.episodes=4", "bc.critic_iterations=2"])
    runner = make_runner(cfg, progress=False)
    runner.step()
    actor, critic = params(runner.alg.actor), params(runner.alg.critic)
    runner.step()  # iteration 1 < 2: the actor stays as cloned
    assert all(torch.equal(a, b) for a, b in zip(actor, params(runner.alg.actor)))
    assert not all(torch.equal(a, b) for a, b in zip(critic, params(runner.alg.critic)))
    runner.step()  # then PPO trains both
    assert not all(torch.equal(a, b) for a, b in zip(actor, params(runner.alg.actor)))


def test_the_anchor_trains_on_the_warm_start_demonstrations_once_ppo_trains_the_actor():
    cfg = config_io.override(preset("quick"), TINY + CARTESIAN + ["bc.steps=5", "bc.episodes=4", "bc.critic_iterations=1",
                                                                 "bc.anchor_steps=2"])
    runner = make_runner(cfg, progress=False)
    assert "bc/anchor_loss" not in runner.step()  # the critic-only iteration
    demos = runner.demonstrations()
    assert np.isfinite(runner.step()["bc/anchor_loss"])
    assert runner.demonstrations() is demos  # collected once, for the warm start and the anchor
    with pytest.raises(UserError, match="bc.anchor_steps"):
        make_runner(config_io.override(preset("quick"), TINY + ["bc.anchor_steps=1"]), progress=False)


def test_the_tracker_follows_the_clip_in_each_nails_strike_plane():
    """The clips' head paths are in the strike-plane frame (x from the pivot toward the nail): for
    nails off to the side the tracker turns them into the world, so the head stays in that plane."""
    from hmamp.motion.features import strike_plane_rotation

    env, tracker = tracker_env(2)
    env.reset(seed=3, placement=np.array([[0.55, 0.2], [0.55, -0.2]]))
    tracker.start(env, np.ones(2, bool), np.random.default_rng(0))
    rot = strike_plane_rotation(env.keypoints()[:, 0], env.targets())
    lateral = []
    for t in range(60):  # the start's offset (0.22 m off the plane) fades, then the wind-up and the strike
        env.step(tracker.actions(env))
        offset = np.einsum("nij,nj->ni", rot, env.keypoints()[:, 6] - env.targets())
        if t >= 45:
            lateral.append(np.abs(offset[:, 1]))
    # m off the strike plane (paths added in the world frame drift to 0.035 m by step 59)
    assert np.max(lateral) < 0.025
