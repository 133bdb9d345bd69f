"""Training runner on the real HammerEnv: configs, reward mixing, run files, kill-and-resume."""

from __future__ import annotations

import csv
import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from hmamp import config as config_io
from hmamp.cli import main
from hmamp.errors import UserError
from hmamp.learn.checkpoint import load_checkpoint, save_checkpoint
from hmamp.learn.config import SCRATCH_INIT_STD, SCRATCH_ITERATIONS, SCRATCH_LEARNING_RATE, TrainConfig, rl_noamp
from hmamp.learn.policy import load_policy, policy_from_checkpoint
from hmamp.learn.presets import preset
from hmamp.learn.runner import AMPRunner
from hmamp.learn.train import make_runner

ROOT = Path(__file__).resolve().parents[1]
MOTIONS = Path(__file__).resolve().parents[2] / "shared/datasets/hammer_motions"
# A tiny run: few envs, short rollouts, one PPO epoch; the networks keep their specified sizes.
TINY = ["num_steps_per_env=4", "ppo.num_learning_epochs=1", "ppo.num_mini_batches=2",
        "amp.batch_size=64", "amp.num_updates=1", "amp.replay_size=2000", "torch_threads=1"]


def tiny_config(style_weight: float = 0.4, num_envs: int = 4) -> TrainConfig:
    cfg = config_io.override(preset("quick"), TINY + [f"style_weight={style_weight}", "num_iterations=2"])
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, num_envs=num_envs))


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def train(args: list[str]) -> int:
    return main(["train", "--no-progress", "--preset", "quick", "--num-envs", "4"]
                + [a for s in TINY for a in ("--set", s)] + args)


def test_hmamp_train_defaults_to_the_motion_prior_alone(tmp_path):
    """The paper's method is the default: no clone, no anchor, the clips only through the style."""
    out = tmp_path / "run"
    assert main(["train", "--no-progress", "--iterations", "1", "--num-envs", "4", "--set", "env.threads=1",
                 "--out", str(out)]) == 0
    cfg = config_io.load(TrainConfig, out / "config.yaml")
    assert cfg == dataclasses.replace(preset("prior"), num_iterations=1, env=cfg.env)
    assert cfg.bc.steps == cfg.bc.anchor_steps == 0 and cfg.style_weight > 0 and cfg.env.start_pose_fraction > 0


def test_presets_and_strict_overrides(tmp_path):
    for name in ("quick", "paper"):  # the paper's networks (prior, clone: half as wide, for the CPU's sake)
        cfg = preset(name)
        assert cfg.ppo.actor_hidden_dims == (512, 256, 128) and cfg.amp.hidden_dims == (1024, 512)
    assert preset("clone").ppo.critic_hidden_dims == (256, 128, 64) and preset("clone").amp.hidden_dims == (512, 256)
    assert preset("paper").env.num_envs == 2048 and preset("paper").amp.grad_penalty == 10.0
    cfg = config_io.override(preset("clone"), ["amp.learning_rate=5e-5", "ppo.num_mini_batches=2"])
    assert cfg.amp.learning_rate == 5e-5 and cfg.ppo.num_mini_batches == 2
    config_io.save(cfg, tmp_path / "config.yaml")
    assert config_io.load(TrainConfig, tmp_path / "config.yaml") == cfg
    with pytest.raises(UserError, match="unknown option"):
        config_io.override(cfg, ["amp.no_such_field=1"])
    with pytest.raises(UserError, match="ill-typed"):
        config_io.override(cfg, ["ppo.num_mini_batches=two"])
    with pytest.raises(UserError):
        preset("gpu")
    assert train(["--set", "motion.history=0", "--out", str(tmp_path / "bad")]) == 2


def test_reward_mixing_and_rl_noamp_has_no_discriminator():
    runner = make_runner(tiny_config(0.4), progress=False)
    stats = runner.collect()
    goal, style = runner.last_rollout["goal"], runner.last_rollout["style"]
    stored = runner.alg.storage.rewards.squeeze(-1)
    # (time-out bootstrapping would add gamma * V on truncated steps; 4-step rollouts never truncate)
    torch.testing.assert_close(stored, 0.6 * goal + 0.4 * style, rtol=1e-6, atol=1e-6)
    assert (style >= 0).all() and (style <= 1).all() and float(style.abs().sum()) > 0
    assert 0.0 <= stats["reward/style"] <= 1.0

    baseline = make_runner(tiny_config(0.0), progress=False)
    assert baseline.style is None
    baseline.collect()
    torch.testing.assert_close(baseline.alg.storage.rewards.squeeze(-1), 0.6 * baseline.last_rollout["goal"])
    assert not any(k.startswith("amp/") for k in baseline.update())


def test_rl_noamp_removes_every_use_of_the_clips_and_nothing_else():
    clone = config_io.override(preset("clone"), ["env.start_pose_fraction=0.5"])
    base = rl_noamp(clone)
    assert base.style_weight == 0 and base.bc.steps == 0 and base.bc.anchor_steps == 0
    assert base.env.start_pose_fraction == 0
    # the clone is gone, so the actor starts from scratch and explores as a fresh learner
    assert (base.ppo.init_std, base.ppo.learning_rate) == (SCRATCH_INIT_STD, SCRATCH_LEARNING_RATE)
    assert base.num_iterations == max(clone.num_iterations, SCRATCH_ITERATIONS)
    assert clone.bc.steps > 0 and clone.style_weight > 0  # the preset itself is left alone
    same = dataclasses.replace(base, style_weight=clone.style_weight, bc=clone.bc, env=clone.env, num_iterations=clone.num_iterations,
                               ppo=dataclasses.replace(base.ppo, init_std=clone.ppo.init_std,
                                                       learning_rate=clone.ppo.learning_rate))
    assert same == clone
    # a recipe without a clone (the paper's) loses its style reward only
    assert rl_noamp(preset("paper")) == dataclasses.replace(preset("paper"), style_weight=0.0)


def test_train_method_rl_noamp_saves_the_baseline_recipe(tmp_path, capsys):
    out = tmp_path / "base"
    assert train(["--method", "rl-noamp", "--iterations", "1", "--set", "ppo.init_std=0.2", "--out", str(out)]) == 0
    cfg = config_io.load(TrainConfig, out / "config.yaml")
    assert cfg.style_weight == 0 and cfg.ppo.init_std == 0.2  # --set applies on top of the baseline
    assert load_checkpoint(out / "checkpoint.pt")["amp"] is None
    capsys.readouterr()
    assert train(["--method", "rl-noamp", "--style-weight", "0.4", "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hmamp: error:") and "style" in err[0]
    assert not (tmp_path / "bad").exists()
    assert main(["train", "--out", str(out), "--resume", "--method", "rl-noamp"]) == 2


def test_time_outs_are_not_bootstrapped():
    """Episodes of 3 steps in a 4-step rollout: the time is observed and the limit is part of the
    task, so the time-out at step 2 stores its reward only (rsl-rl would add gamma * V(s))."""
    runner = make_runner(config_io.override(tiny_config(0.0), ["env.episode_steps=3"]), progress=False)
    runner.collect()
    assert runner.alg.storage.dones.squeeze(-1)[2].all()
    torch.testing.assert_close(runner.alg.storage.rewards.squeeze(-1), 0.6 * runner.last_rollout["goal"])


def test_critic_learning_rate_steps_the_critic_at_its_own_rate():
    """One update (two minibatch Adam steps) at lr 1e-6 (actor) and 1e-2 (critic): an Adam step
    moves each weight by about its rate, so the critic's weights move ~1e4 times further."""
    runner = make_runner(config_io.override(tiny_config(0.0), ["ppo.learning_rate=1e-6", "ppo.critic_learning_rate=1e-2"]), progress=False)
    before = [[p.detach().clone() for p in m.parameters()] for m in (runner.alg.actor, runner.alg.critic)]
    runner.collect()
    runner.update()
    moved = [max(float((p - b).abs().max()) for p, b in zip(m.parameters(), bs))
             for m, bs in zip((runner.alg.actor, runner.alg.critic), before)]
    assert moved[0] < 3e-6 and moved[1] > 5e-3
    with pytest.raises(UserError, match="ppo.critic_learning_rate"):
        make_runner(config_io.override(tiny_config(0.0), ["ppo.critic_learning_rate=1e-3", "ppo.schedule=adaptive"]), progress=False)


def mixed_advantages(style_share: float, goal_scale: float) -> torch.Tensor:
    """A fixed rollout's advantages, its goal rewards multiplied by ``goal_scale``."""
    torch.manual_seed(0)
    runner = make_runner(config_io.override(tiny_config(0.4), [f"ppo.style_share={style_share}"]), progress=False)
    runner.collect()
    st, g = runner.alg.storage, torch.Generator().manual_seed(1)
    st.rewards = goal_scale * torch.randn(st.rewards.shape, generator=g)
    style = torch.rand(st.rewards.shape, generator=g)
    st.values.zero_()
    st.dones.zero_()
    for m in runner.alg.critic.modules():  # V = 0 at the rollout's end too
        if isinstance(m, torch.nn.Linear):
            torch.nn.init.zeros_(m.weight), torch.nn.init.zeros_(m.bias)
    if style_share > 0:
        runner.alg.add_style_rewards(style)
    else:
        st.rewards += style
    runner.alg.compute_returns(runner.obs)
    return st.advantages.clone()


def test_style_share_keeps_the_style_its_say_however_large_the_goal_returns_grow():
    """Two value heads: a goal reward 1000x larger leaves the mixed advantages as they were; with
    one critic the summed advantages then follow the goal alone."""
    assert mixed_advantages(0.5, 1.0).shape[-1] == 1
    torch.testing.assert_close(mixed_advantages(0.5, 1000.0), mixed_advantages(0.5, 1.0), atol=1e-4, rtol=1e-4)
    one_critic = [mixed_advantages(0.0, k) for k in (1.0, 1000.0)]
    assert (one_critic[0] - one_critic[1]).abs().max() > 0.1


def test_style_share_is_ignored_without_a_style_reward():
    """The style-0 control of a two-head recipe changes nothing else: the same weights after training."""
    weights = []
    for share in (0.0, 0.5):
        torch.manual_seed(0)
        runner = make_runner(config_io.override(tiny_config(0.0), [f"ppo.style_share={share}"]), progress=False)
        runner.learn()
        weights.append(torch.cat([p.detach().flatten() for p in runner.alg.critic.parameters()]))
    torch.testing.assert_close(weights[0], weights[1], atol=0, rtol=0)
    with pytest.raises(UserError, match="ppo.style_share"):
        make_runner(config_io.override(tiny_config(0.4), ["ppo.style_share=1"]), progress=False)


def test_quick_run_writes_config_checkpoint_events_policy(tmp_path):
    out = tmp_path / "run"
    assert train(["--iterations", "2", "--out", str(out)] + (["--motions", str(MOTIONS)] if MOTIONS.is_dir() else [])) == 0
    cfg = config_io.load(TrainConfig, out / "config.yaml")
    assert cfg.num_iterations == 2 and cfg.env.num_envs == 4
    state = load_checkpoint(out / "checkpoint.pt")
    assert state["iteration"] == 2 and state["amp"] is not None
    assert list(out.glob("events.out.tfevents.*"))
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(str(out))
    ea.Reload()
    tags = set(ea.Tags()["scalars"])
    assert {"amp/disc_loss", "amp/grad_penalty", "amp/D_ref", "amp/D_policy", "reward/style", "perf/steps_per_s"} <= tags
    rows = read_csv(out / "metrics.csv")
    assert [int(r["iteration"]) for r in rows] == [1, 2] and "amp/disc_loss" in rows[0]
    policy = load_policy(out / "policy.pt")
    obs = np.random.default_rng(0).normal(size=(3, policy.obs_dim)).astype(np.float32)
    assert policy.act(obs).shape == (3, 7)
    np.testing.assert_allclose(policy_from_checkpoint(out / "checkpoint.pt").act(obs), policy.act(obs), rtol=1e-6)
    assert [list(x) for x in policy.obs_layout] == state["obs_layout"]
    # A second start into the same folder is refused; resuming a finished run is a no-op.
    assert train(["--out", str(out)]) == 2


def test_kill_and_resume(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "hmamp", "train", "--no-progress", "--preset", "quick", "--num-envs", "4",
           "--iterations", "1000", "--out", str(out), "--set", "save_interval=1"]
    cmd += [a for s in TINY for a in ("--set", s)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    ckpt = out / "checkpoint.pt"
    try:
        deadline = time.time() + 60
        while time.time() < deadline and proc.poll() is None:
            if ckpt.exists() and load_checkpoint(ckpt)["iteration"] >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        time.sleep(0.03)  # somewhere inside the next iteration (or the next checkpoint write)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    done = load_checkpoint(ckpt)["iteration"]  # loads: no corrupted file
    assert done >= 2
    assert main(["train", "--no-progress", "--out", str(out), "--resume", "--iterations", str(done + 2)]) == 0
    state = load_checkpoint(ckpt)
    assert state["iteration"] == done + 2 and state["total_steps"] == (done + 2) * 4 * 4
    rows = read_csv(out / "metrics.csv")
    assert [int(r["iteration"]) for r in rows] == list(range(1, done + 3))
    assert (out / "policy.pt").exists()
    assert not list(out.glob(".*.tmp"))  # a write cut by the kill leaves no stray temporary file
    # Resuming cannot change the recipe.
    assert main(["train", "--out", str(out), "--resume", "--seed", "3"]) == 2


def test_mismatched_checkpoint_refused(tmp_path, capsys):
    out = tmp_path / "run"
    assert train(["--iterations", "1", "--out", str(out)]) == 0
    state = load_checkpoint(out / "checkpoint.pt")
    state["obs_layout"] = state["obs_layout"][:-1]  # as if trained without the last observation group
    save_checkpoint(out / "checkpoint.pt", {k: v for k, v in state.items() if k not in ("format", "version")})
    runner = make_runner(tiny_config(), progress=False)
    with pytest.raises(UserError, match="observation layout"):
        runner.load(out / "checkpoint.pt")
    capsys.readouterr()
    assert main(["train", "--no-progress", "--out", str(out), "--resume", "--iterations", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hmamp: error:") and "observation layout" in err and "\n" not in err
    with pytest.raises(UserError, match="observation layout"):
        load_policy(out / "policy.pt", obs_layout=state["obs_layout"])


def test_metrics_csv_grows_columns_and_drops_rows_after_checkpoint(tmp_path):
    from hmamp.learn.logger import MetricsCSV

    path = tmp_path / "metrics.csv"
    log = MetricsCSV(path, keep_until=0)
    log.append({"iteration": 1, "reward/goal": 0.5})
    log.append({"iteration": 2, "reward/goal": 0.25, "episode/success": 1.0})  # a new column: rewritten
    log.append({"iteration": 3, "reward/goal": 0.125})
    with open(path, "a") as f:
        f.write("4,0.0")  # a row cut by a kill
    rows = read_csv(path)
    assert rows[0]["episode/success"] == "" and rows[1]["episode/success"] == "1.0" and len(rows) == 4
    MetricsCSV(path, keep_until=2)
    rows = read_csv(path)
    assert [r["iteration"] for r in rows] == ["1", "2"] and float(rows[1]["reward/goal"]) == 0.25


def test_exported_policy_matches_the_trained_actor(tmp_path):
    runner = make_runner(tiny_config(), progress=False)
    runner.step()  # one update moves the weights and the observation normaliser off their initial values
    runner.export(tmp_path / "policy.pt")
    policy = load_policy(tmp_path / "policy.pt", obs_layout=runner.env.obs_layout)
    obs = runner.env.reset()
    with torch.no_grad():
        want = runner.alg.get_policy()(runner._obs(obs)).numpy()
    np.testing.assert_allclose(policy.act(obs), want, rtol=1e-5, atol=1e-6)
    assert float(runner.alg.get_policy().obs_normalizer.count) > 0


def test_reference_starts_come_from_the_clips():
    cfg = config_io.override(tiny_config(0.4), ["env.start_pose_fraction=1.0"])
    runner = make_runner(cfg, progress=False)
    assert runner.env.start_poses is not None and runner.env.start_poses.poses.shape[1] >= 5
    heights = runner.env.keypoints()[:, 6, 2] - runner.env.targets()[:, 2]
    home = make_runner(tiny_config(0.4), progress=False)
    home_height = home.env.keypoints()[:, 6, 2] - home.env.targets()[:, 2]
    assert np.abs(heights - home_height).max() > 0.02  # the episodes start along the clip's swing


def test_reference_time_scale_plays_the_clips_slower():
    fast = make_runner(tiny_config(0.4), progress=False)
    slow = make_runner(config_io.override(tiny_config(0.4), ["motion.time_scale=2.5"]), progress=False)
    assert slow.style.motion.dt == pytest.approx(fast.style.motion.dt / 2.5)
    # 2.5x more reference frames per clip: the same swing spread over 2.5x the time
    assert len(slow.style.motion.frames[0]) == pytest.approx(2.5 * len(fast.style.motion.frames[0]), rel=0.05)


def _knock_in_env0_at_step4(runner: AMPRunner, budget: float = 1.0) -> torch.Tensor:
    """The knock payouts of two made-up steps of two envs: env 0 (style 0.2, 0.6; mean 0.4)
    knocks at its episode step 4 (worth ``budget`` by the env's time budget), env 1 does not."""
    runner.style.restart()
    r_s = torch.tensor([[0.2, 0.5], [0.6, 0.5]])
    ended = np.array([[False, False], [True, False]])
    info = [({"knock": ended[t], "knock_budget": np.full(2, budget)}, ended[t]) for t in range(2)]
    return runner.style._end_payouts(r_s, info, beta=0.4)


def test_style_payout_knock_pays_the_whole_episode_style_at_the_knock_only():
    cfg = config_io.override(tiny_config(0.4, num_envs=2), ["style_payout=knock", "env.episode_steps=10"])
    runner = make_runner(cfg, progress=False)
    runner.collect()
    assert (runner.last_rollout["style"] == 0).all()  # judged, but not paid per step
    torch.testing.assert_close(runner.alg.storage.rewards.squeeze(-1), 0.6 * runner.last_rollout["goal"])
    g = cfg.ppo.gamma
    payout = 0.4 * 0.4 * sum(g**k for k in range(10))  # mean 0.4 over a whole 10-step episode
    expected = torch.tensor([[0.0, 0.0], [payout, 0.0]])
    torch.testing.assert_close(_knock_in_env0_at_step4(runner), expected, rtol=1e-5, atol=1e-6)
    # inside a strike time budget the payout is not discounted by the knock's step, as the force term
    budgeted = make_runner(config_io.override(cfg, ["env.force_budget_steps=3"]), progress=False)
    budget = budgeted.env.knock_budget(np.array([4]))[0]
    assert budget == pytest.approx(g**-3)
    torch.testing.assert_close(_knock_in_env0_at_step4(budgeted, budget)[1, 0], torch.tensor(payout * g**-3),
                               rtol=1e-5, atol=1e-6)


def test_style_payout_beat_pays_each_step_before_the_beat_only():
    cfg = config_io.override(tiny_config(0.4, num_envs=2), ["style_payout=beat", "env.strike_after_steps=3"])
    runner = make_runner(cfg, progress=False)
    runner.collect()
    steps = cfg.num_steps_per_env
    episode_step = np.stack([np.arange(steps), np.arange(steps) + 2], axis=1)  # env 1 two steps later
    no_end = [({"knock": np.zeros(2, bool), "rest": np.zeros(2)}, np.zeros(2, bool))] * steps
    _, paid, _ = runner.style.rewards(no_end, episode_step, 1.0)
    judged, _ = runner.style.amp.style_reward(runner.style.windows.reshape(steps * 2, -1))
    expected = judged.reshape(steps, 2).cpu() * torch.from_numpy(episode_step < 3)
    assert (judged.reshape(steps, 2)[3:] > 0).any() and (expected[3:, 0] == 0).all() and (expected[1:, 1] == 0).all()
    torch.testing.assert_close(paid, expected)
    with pytest.raises(UserError, match="style_payout"):
        make_runner(config_io.override(tiny_config(0.4), ["style_payout=beat"]), progress=False)


def test_style_payout_step_pays_an_episode_its_blows_end_the_rest_at_its_mean_style():
    """A knock that ends the episode must not cost the style reward its remaining steps would earn."""
    runner = make_runner(config_io.override(tiny_config(0.4, num_envs=2), ["env.episode_steps=10"]), progress=False)
    runner.style.restart()
    r_s = torch.tensor([[0.2, 0.5], [0.6, 0.5]])
    ended = np.array([[False, False], [True, False]])
    rest = np.array([[0.0, 0.0], [7.5, 0.0]])  # env 0 ends by its blows at step 2 and forgoes 7.5 steps
    info = [({"knock": ended[t], "rest": rest[t]}, ended[t]) for t in range(2)]
    expected = torch.tensor([[0.0, 0.0], [0.4 * 0.4 * 7.5, 0.0]])  # beta * mean(0.2, 0.6) * rest
    torch.testing.assert_close(runner.style._end_payouts(r_s, info, beta=0.4), expected)


def test_recorded_windows_carry_their_episode_start_padding():
    """The padding count stored with each policy window is exactly its repeated first frame."""
    cfg = config_io.override(tiny_config(num_envs=4), ["motion.history=8", "env.episode_steps=20", "num_steps_per_env=24"])
    runner = make_runner(cfg, progress=False)
    runner.collect()
    buf, w = runner.style.amp.replay, cfg.motion.history + 1
    windows = buf.data[: buf.size].reshape(buf.size, w, -1)
    pad = buf.pad[: buf.size]
    assert set(pad.tolist()) == set(range(w - 1))  # two episodes: every padding from H - 1 to 0
    for k in range(1, w - 1):
        x = windows[pad == k]
        assert (x[:, : k + 1] == x[:, k : k + 1]).all()  # the first k + 1 frames: the episode's first
        assert (x[:, k + 1] != x[:, k]).any(-1).all()  # then the arm has moved
    assert (windows[pad == 0][:, 0] != windows[pad == 0][:, 1]).any(-1).all()


def test_upswing_height_and_head_features_reach_the_discriminator_and_the_starts():
    cfg = config_io.override(tiny_config(0.4), ["motion.features=head", "motion.upswing_height=0.2",
                                                 "env.start_pose_fraction=1.0"])
    runner = make_runner(cfg, progress=False)
    whole = make_runner(config_io.override(tiny_config(0.4), ["env.start_pose_fraction=1.0"]), progress=False)
    assert runner.style.feature_index == [14, 15, 16]  # the head's place relative to the target, m
    assert len(runner.style.motion.frames[0]) < len(whole.style.motion.frames[0])  # the clip's start is cut
    assert runner.style.motion.frames[0][0, 16] >= 0.2 > whole.style.motion.frames[0][0, 16]
    assert runner.env.start_poses.poses.shape[1] < whole.env.start_poses.poses.shape[1]  # starts: the cut clip
    with pytest.raises(UserError, match="motion.upswing_height"):
        make_runner(config_io.override(tiny_config(0.4), ["motion.upswing_height=-0.1"]), progress=False)


def test_level_reference_starts_hold_the_hammer_face_down():
    from hmamp.motion.features import amp_features

    def start_pitches(option: str) -> np.ndarray:
        cfg = config_io.override(tiny_config(0.4, num_envs=16), ["env.start_pose_fraction=1.0", f"env.start_pose_pitch={option}"])
        runner = make_runner(cfg, progress=False)
        axis = amp_features(runner.env.keypoints(), runner.env.targets())[:, 6:9]  # tool axis, strike plane
        return np.degrees(np.arctan2(axis[:, 2], axis[:, 0]))

    assert np.abs(start_pitches("level")).max() < 5.0  # deg
    assert np.abs(start_pitches("clip")).max() > 20.0
    with pytest.raises(UserError, match="start_pose_pitch"):
        make_runner(config_io.override(tiny_config(0.4), ["env.start_pose_pitch=up"]), progress=False)


def test_a_cartesian_run_trains_and_its_policy_evaluates_with_six_actions(tmp_path, capsys):
    out = tmp_path / "cart"
    assert train(["--set", "num_iterations=2", "--set", "env.action_mode=cartesian", "--out", str(out)]) == 0
    policy = load_policy(out / "policy.pt")
    assert policy.action_dim == 6 and dict(policy.obs_layout)["prev_action"] == 6
    capsys.readouterr()
    assert main(["evaluate", "--method", "hmamp", "--run", str(out), "--trials", "2", "--envs", "2"]) == 0
    assert "hmamp: 2 trials" in capsys.readouterr().out


def test_loading_a_policy_leaves_the_global_random_stream_alone(tmp_path):
    """The time-to-skill benchmark loads the exported policy mid-run: training must go on as without."""
    runner = make_runner(tiny_config(), progress=False)
    runner.export(tmp_path / "policy.pt")
    torch.manual_seed(123)
    want = torch.rand(3)
    torch.manual_seed(123)
    load_policy(tmp_path / "policy.pt", obs_layout=runner.env.obs_layout)
    torch.testing.assert_close(torch.rand(3), want)


def test_init_from_starts_the_networks_from_another_runs_checkpoint(tmp_path):
    out = tmp_path / "task"
    assert train(["--iterations", "1", "--style-weight", "0", "--out", str(out)]) == 0
    state = load_checkpoint(out / "checkpoint.pt")
    runner = make_runner(dataclasses.replace(tiny_config(0.4), init_from=str(out / "checkpoint.pt")), progress=False)
    saved = state["ppo"]["actor_state_dict"]
    assert all(torch.equal(v, saved[k]) for k, v in runner.alg.actor.state_dict().items())
    assert runner.style is not None and runner.iteration == 0  # a new run: its own discriminator and counters
    fresh = make_runner(tiny_config(0.4), progress=False)
    assert not all(torch.equal(v, saved[k]) for k, v in fresh.alg.actor.state_dict().items())
    with pytest.raises(UserError, match="checkpoint"):
        make_runner(dataclasses.replace(tiny_config(0.4), init_from=str(tmp_path / "none.pt")), progress=False)
