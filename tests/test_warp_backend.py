"""Parity of the MuJoCo Warp backend (on Warp's CPU device) with the CPU MuJoCo backend.

The same scripted strike and the same random-action episode run on both: knock or not and the
failures must be identical, peak force, impulse and nail depth within 10 %, and the joint
trajectories close until the first contact. The first run compiles Warp's kernels (about 70 s
on 2 cores; Warp caches them, later runs take seconds).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hmamp.errors import UserError
from hmamp.sim.arm import make_backend
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks.hammer.env import HammerEnv
from hmamp.sim.env_config import check_config
from hmamp.tasks.hammer.scene import load_model
from hmamp.tasks.hammer.scripted import scripted_strike_actions

NAILS = np.array([[0.6, 0.0], [0.52, 0.12]])


@pytest.fixture(scope="module")
def warp_cpu():
    wp = pytest.importorskip("warp", reason="warp-lang is not installed (make install installs it)")
    try:
        wp.init()
        wp.get_device("cpu")
    except Exception as e:  # pragma: no cover - only where Warp cannot start
        pytest.skip(f"Warp's CPU device cannot start: {e}")
    return wp


def make_env(backend: str, **kw) -> HammerEnv:
    cfg = check_config(EnvConfig(num_envs=2, threads=2, obs_noise=False, **kw))
    if backend == "cpu":
        return HammerEnv(cfg, seed=0)
    from hmamp.sim.warp_backend import WarpBackend

    model = load_model()
    model.opt.timestep = cfg.timestep
    return HammerEnv(cfg, seed=0, backend=WarpBackend(model, cfg.num_envs, device="cpu"))


def episode(env: HammerEnv, actions: np.ndarray) -> dict:
    """Run ``actions`` (T, 2, 7) until both envs are done; per env: peak force (N), impulse
    (N*s, 3), deepest nail depth (m), knocked, failed, first step with head-nail force, and the
    joint positions (T, 2, 7) rad."""
    n = env.num_envs
    out = {"peak": np.zeros(n), "impulse": np.zeros((n, 3)), "depth": np.zeros(n), "knock": np.zeros(n, bool),
           "failure": np.zeros(n, bool), "first_contact": np.full(n, len(actions)), "q": []}
    done = np.zeros(n, bool)
    for t, a in enumerate(actions):
        _, _, term, trunc, info = env.step(a)
        s, live = info["signals"], ~done
        out["q"].append(np.where(live[:, None], env.backend.qpos[:, :7], np.nan))
        out["peak"][live] = np.maximum(out["peak"][live], s["peak_force"][live])
        out["depth"][live] = np.maximum(out["depth"][live], s["nail_depth"][live])
        out["impulse"][live] += s["impulse"][live]
        out["knock"][live] |= info["knock"][live]
        out["failure"][live] |= info["failure"][live]
        touched = live & ((s["peak_force"] > 0) | info["failure"]) & (out["first_contact"] == len(actions))
        out["first_contact"][touched] = t
        done |= term | trunc
        if done.all():
            break
    out["q"] = np.array(out["q"])
    return out


def assert_parity(c: dict, w: dict, q_tol: float) -> None:
    np.testing.assert_array_equal(c["knock"], w["knock"])
    np.testing.assert_array_equal(c["failure"], w["failure"])
    np.testing.assert_allclose(w["peak"], c["peak"], rtol=0.10)
    np.testing.assert_allclose(w["depth"], c["depth"], rtol=0.10)
    np.testing.assert_allclose(np.linalg.norm(w["impulse"], axis=1), np.linalg.norm(c["impulse"], axis=1), rtol=0.10)
    for i in range(len(c["knock"])):
        until = min(c["first_contact"][i], w["first_contact"][i])
        assert until > 0
        dq = np.abs(c["q"][:until, i] - w["q"][:until, i]).max()
        assert dq < q_tol, f"env {i}: joints differ by {dq:.2e} rad before the contact at step {until}"


def test_scripted_strike_parity(warp_cpu):
    res = {}
    for backend in ("cpu", "warp"):
        env = make_env(backend, randomize=False)
        env.reset(placement=NAILS)
        res[backend] = episode(env, scripted_strike_actions(env, speed=0.3))
        env.close()
    c, w = res["cpu"], res["warp"]
    assert c["knock"].all() and not c["failure"].any()  # the strike drives both nails on the CPU ...
    assert (c["peak"] > 100).all() and (c["depth"] > 0).all()
    np.testing.assert_array_equal(c["first_contact"], w["first_contact"])  # ... and touches at the same step
    assert_parity(c, w, q_tol=1e-4)


def test_random_episode_parity(warp_cpu):
    """Random actions, each held for 25 steps (0.5 s, long enough to swing the arm into the table), with
    per-episode friction and PD-gain randomisation (the same draws on both backends)."""
    actions = np.repeat(np.random.default_rng(1).uniform(-2, 2, (4, 2, 7)), 25, axis=0)[:80].astype(np.float32)
    res = {}
    for backend in ("cpu", "warp"):
        env = make_env(backend, randomize=True)
        env.reset(seed=5, placement=NAILS)
        res[backend] = episode(env, actions)
        env.close()
    assert res["cpu"]["failure"].tolist() == [True, False]  # env 0 hits something at step 78, env 1 nothing
    assert_parity(res["cpu"], res["warp"], q_tol=1e-3)


def test_backend_choice_is_checked():
    from hmamp.sim.backend import MujocoBackend

    assert isinstance(make_backend(EnvConfig(num_envs=1), load_model()), MujocoBackend)  # the default
    with pytest.raises(UserError, match="env.backend"):
        check_config(EnvConfig(backend="gpu"))


def test_bench_warp_beside_cpu(warp_cpu, tmp_path, capsys):
    from hmamp.cli import main

    out = tmp_path / "b.json"
    assert main(["bench", "sim", "--backend", "warp", "--envs", "2", "--seconds", "0.4", "--threads", "1",
                 "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["warp_env_steps_per_s"] > 0 and res["cpu_env_steps_per_s"] > 0 and res["warp_device"]
    assert res["warp_over_cpu"] == pytest.approx(res["warp_env_steps_per_s"] / res["cpu_env_steps_per_s"], rel=1e-2, abs=1e-3)
    capsys.readouterr()
    assert main(["bench", "sim", "--backend", "gpu"]) == 2
    assert "hmamp: error:" in capsys.readouterr().err


def test_train_and_evaluate_on_warp(warp_cpu, tmp_path, capsys):
    """``hmamp train --set env.backend=warp`` trains (tiny) and saves the choice; evaluate runs on it."""
    from hmamp.cli import main

    tiny = ["num_steps_per_env=4", "ppo.num_learning_epochs=1", "ppo.num_mini_batches=2", "amp.batch_size=64",
            "amp.num_updates=1", "amp.replay_size=2000", "torch_threads=1", "env.backend=warp"]
    out = tmp_path / "run"
    assert main(["train", "--no-progress", "--preset", "quick", "--num-envs", "2", "--iterations", "1", "--out", str(out)]
                + [a for s in tiny for a in ("--set", s)]) == 0
    assert "backend: warp" in (out / "config.yaml").read_text()
    assert main(["evaluate", "--method", "hmamp", "--run", str(out), "--trials", "2", "--envs", "2",
                 "--backend", "warp", "--json", str(tmp_path / "e.json")]) == 0
    assert json.loads((tmp_path / "e.json").read_text())["summary"]


def test_diverging_world_resets_alone(warp_cpu):
    cfg = check_config(EnvConfig(num_envs=3, obs_noise=False))
    from hmamp.sim.warp_backend import WarpBackend

    env = HammerEnv(cfg, seed=0, backend=WarpBackend(load_model(), 3, device="cpu"))
    for _ in range(3):
        env.step(np.zeros((3, 7), np.float32))
    be = env.backend
    be.set_state([1], be.qpos[[1]], np.full((1, be.nv), 1e9), be.act[[1]])  # blow up world 1
    _, rew, term, trunc, info = env.step(np.zeros((3, 7), np.float32))
    assert info["diverged"] == 1 and trunc[1] and not trunc[0] and not trunc[2] and rew[1] == 0.0
    assert env.episode_step.tolist() == [4, 0, 4]
    _, _, _, trunc, info = env.step(np.zeros((3, 7), np.float32))
    assert info["diverged"] == 0 and np.isfinite(be.qvel).all() and np.isfinite(be.sensordata).all()


def test_a_world_that_runs_out_of_constraint_rows_counts_as_diverged(warp_cpu):
    """With room for 4 rows per world (the nail's friction takes one), the strike's head-nail
    contact (4 rows) overflows: that world is reported diverged and reset, the other is not."""
    from hmamp.sim.warp_backend import WarpBackend

    cfg = check_config(EnvConfig(num_envs=2, obs_noise=False, randomize=False))
    env = HammerEnv(cfg, seed=0, backend=WarpBackend(load_model(), 2, device="cpu", njmax=4))
    env.reset(placement=NAILS)
    for t, a in enumerate(scripted_strike_actions(env, speed=0.3)[:78]):  # env 0 touches at step 77
        _, _, _, trunc, info = env.step(a)
        assert info["diverged"] == (1 if t == 77 else 0), t
    assert trunc.tolist() == [True, False] and env.episode_step.tolist() == [0, 78]
