"""Throughput of HammerEnv against the raw C limit of the same compiled model.

* env: ``HammerEnv.step`` with a uniform random policy, control steps (all envs) per second;
* rollout: the same per-env models stepped by one ``mujoco.rollout`` call of many control
  steps (random controls, ``nsub`` substeps each) with the same threads: no Python at all.

``backend="warp"`` measures the env on the MuJoCo Warp backend (Warp's preferred device) and,
beside it, on the CPU backend with the same envs and seconds; the Warp figure excludes the
start-up (kernel compilation or cache load), which is reported on its own.
"""

from __future__ import annotations

import os
import time

import numpy as np

from hmamp.progress import bar
from hmamp.sim.env import EnvConfig, HammerEnv


def bench_env(num_envs: int, seconds: float, threads: int = 0, seed: int = 0, progress: bool = True,
              backend: str = "cpu") -> dict:
    t_start = time.perf_counter()
    env = HammerEnv(EnvConfig(num_envs=num_envs, threads=threads, backend=backend), seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (64, num_envs, 7)).astype(np.float32)
    for k in range(5):
        env.step(actions[k])
    startup = time.perf_counter() - t_start
    steps, t0 = 0, time.perf_counter()
    with bar(None, f"bench env ({backend})", unit="step", disable=not progress) as pb:
        while time.perf_counter() - t0 < seconds:
            env.step(actions[steps % 64])
            steps += 1
            pb.update(1)
    dt = time.perf_counter() - t0
    out = {"env_steps_per_s": steps * num_envs / dt, "threads": env.backend.threads, "nsub": env.nsub,
           "startup_s": startup, "device": str(getattr(env.backend, "device", "cpu"))}
    env.close()
    return out


def bench_rollout(num_envs: int, seconds: float, threads: int = 0, seed: int = 0, chunk: int = 50) -> dict:
    """Raw C throughput: the controls of ``chunk`` random-policy env steps, replayed from the
    same start states by one rollout call (all substeps in C, no Python in between)."""
    from mujoco import rollout

    env = HammerEnv(EnvConfig(num_envs=num_envs, threads=threads), seed=seed)
    be, nsub = env.backend, env.nsub
    rng = np.random.default_rng(seed)
    state0 = be._state.copy()
    ctrls = []
    for _ in range(chunk):
        env.step(rng.uniform(-1, 1, (num_envs, 7)).astype(np.float32))
        ctrls.append(env._ctrl.copy())
    ctrl = np.repeat(np.stack(ctrls, axis=1), nsub, axis=1)  # (N, chunk*nsub, nu)
    out_state = np.empty((num_envs, chunk * nsub, be.nstate))
    out_sens = np.empty((num_envs, chunk * nsub, be.nsensordata))
    with rollout.Rollout(nthread=be.threads if be.threads > 1 else 0) as pool:
        pool.rollout(be.models, be._datas, state0, ctrl, state=out_state, sensordata=out_sens)
        calls, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            pool.rollout(be.models, be._datas, state0, ctrl, skip_checks=True, nstep=chunk * nsub, state=out_state, sensordata=out_sens)
            calls += 1
        dt = time.perf_counter() - t0
    env.close()
    return {"rollout_steps_per_s": calls * chunk * num_envs / dt}


def bench_sim(num_envs: int = 64, seconds: float = 20.0, threads: int = 0, progress: bool = True,
              backend: str = "cpu") -> dict:
    if backend == "warp":
        return bench_warp(num_envs, seconds, threads, progress)
    env = bench_env(num_envs, seconds / 2, threads, progress=progress)
    raw = bench_rollout(num_envs, seconds / 2, threads)
    return {
        "num_envs": num_envs,
        "threads": env["threads"],
        "cpu_count": os.cpu_count(),
        "substeps": env["nsub"],
        "env_steps_per_s": round(env["env_steps_per_s"], 1),
        "rollout_steps_per_s": round(raw["rollout_steps_per_s"], 1),
        "ratio": round(env["env_steps_per_s"] / raw["rollout_steps_per_s"], 3),
    }


def bench_warp(num_envs: int, seconds: float, threads: int = 0, progress: bool = True) -> dict:
    """Env steps/s on the Warp backend beside the CPU backend's (half the seconds each)."""
    warp = bench_env(num_envs, seconds / 2, threads, progress=progress, backend="warp")
    cpu = bench_env(num_envs, seconds / 2, threads, progress=progress)
    return {
        "num_envs": num_envs,
        "substeps": warp["nsub"],
        "cpu_count": os.cpu_count(),
        "warp_device": warp["device"],
        "warp_startup_s": round(warp["startup_s"], 1),
        "warp_env_steps_per_s": round(warp["env_steps_per_s"], 1),
        "cpu_threads": cpu["threads"],
        "cpu_env_steps_per_s": round(cpu["env_steps_per_s"], 1),
        "warp_over_cpu": round(warp["env_steps_per_s"] / cpu["env_steps_per_s"], 3),
    }
