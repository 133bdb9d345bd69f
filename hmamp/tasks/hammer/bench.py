"""Throughput of HammerEnv against the raw C limit of the same compiled model.

* env: ``HammerEnv.step`` with a uniform random policy, control steps (all envs) per second, as
  the learner steps it (``env.signals`` off: evaluation's per-step physics figures not made);
  ``env_signals``: the same with them, as evaluation steps it;
* rollout: the same per-env models stepped by ``mujoco.rollout`` with the same threads, from the
  same states and with the controls the env produced, without any Python in between, two ways:
  ``per_step``, one call per control step (``nsub`` substeps), which is what the env must do
  since the policy acts between control steps: ``ratio`` = env / this is the share left to the
  physics after the Python around it (goal >= 0.85);
  ``chunked``, one call of ``chunk`` control steps: the C ceiling, no return to Python at all
  (``ratio_chunked``; below ``ratio`` by the per-call cost of switching between 256 models).

``action_mode`` is the env's (the presets train ``cartesian``: the twist's Jacobians are part of
the env's Python work). ``backend="warp"`` measures the env on the MuJoCo Warp backend (Warp's
preferred device) and, beside it, on the CPU backend with the same envs and seconds; the Warp
figure excludes the start-up (kernel compilation or cache load), which is reported on its own.
"""

from __future__ import annotations

import os
import time

import numpy as np
from mujoco import rollout

from hmamp.progress import bar
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks.hammer.env import HammerEnv


def bench_env(num_envs: int, seconds: float, threads: int = 0, seed: int = 0, progress: bool = True,
              backend: str = "cpu") -> dict:
    t_start = time.perf_counter()
    env = HammerEnv(EnvConfig(num_envs=num_envs, threads=threads, backend=backend), seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (64, num_envs, env.action_dim)).astype(np.float32)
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


def bench_cpu(num_envs: int, seconds: float, threads: int = 0, seed: int = 0, chunk: int = 50,
              action_mode: str = "cartesian", progress: bool = True) -> dict:
    """Interleaved rounds, so that a load from elsewhere hits all three alike: ``chunk`` env steps
    of a random policy, then their controls replayed from the same start state by raw rollout
    calls, per control step and chunked; every other round the env makes its signals
    (``env_signals``). Returns each figure's median over the rounds."""
    env = HammerEnv(EnvConfig(num_envs=num_envs, threads=threads, action_mode=action_mode), seed=seed)
    be, nsub = env.backend, env.nsub
    rng = np.random.default_rng(seed)
    out_state = np.empty((num_envs, chunk * nsub, be.nstate))
    out_sens = np.empty((num_envs, chunk * nsub, be.nsensordata))
    step_state = np.empty((num_envs, nsub, be.nstate))
    step_sens = np.empty((num_envs, nsub, be.nsensordata))
    rates: dict[str, list[float]] = {"env": [], "env_signals": [], "per_step": [], "chunked": []}
    t_end = time.perf_counter() + seconds
    with rollout.Rollout(nthread=be.threads if be.threads > 1 else 0) as pool, \
            bar(None, "bench sim", unit="round", disable=not progress) as pb:
        while time.perf_counter() < t_end or not rates["env_signals"]:
            actions = rng.uniform(-1, 1, (chunk, num_envs, env.action_dim)).astype(np.float32)
            state0, ctrls = be._state.copy(), []
            env.signals = len(rates["env"]) > len(rates["env_signals"])
            t0 = time.perf_counter()
            for a in actions:
                env.step(a)
                ctrls.append(env._ctrl.copy())
            rates["env_signals" if env.signals else "env"].append(chunk * num_envs / (time.perf_counter() - t0))
            ctrl = np.repeat(np.stack(ctrls, axis=1), nsub, axis=1)  # (N, chunk*nsub, nu)
            steps = [np.ascontiguousarray(ctrl[:, k * nsub:(k + 1) * nsub]) for k in range(chunk)]
            t0 = time.perf_counter()
            state = state0
            for c in steps:
                pool.rollout(be.models, be._datas, state, c, skip_checks=True, nstep=nsub, state=step_state,
                             sensordata=step_sens)
                state = step_state[:, -1].copy()
            rates["per_step"].append(chunk * num_envs / (time.perf_counter() - t0))
            t0 = time.perf_counter()
            pool.rollout(be.models, be._datas, state0, ctrl, skip_checks=True, nstep=chunk * nsub, state=out_state,
                         sensordata=out_sens)
            rates["chunked"].append(chunk * num_envs / (time.perf_counter() - t0))
            pb.update(1)
    env.close()
    return {k: float(np.median(v)) for k, v in rates.items()} | {"threads": be.threads, "nsub": nsub,
                                                                   "rounds": len(rates["env"])}


def bench_sim(num_envs: int = 256, seconds: float = 20.0, threads: int = 0, progress: bool = True,
              backend: str = "cpu", action_mode: str = "cartesian") -> dict:
    if backend == "warp":
        return bench_warp(num_envs, seconds, threads, progress)
    r = bench_cpu(num_envs, seconds, threads, action_mode=action_mode, progress=progress)
    return {
        "num_envs": num_envs,
        "action_mode": action_mode,
        "threads": r["threads"],
        "cpu_count": os.cpu_count(),
        "substeps": r["nsub"],
        "rounds": r["rounds"],
        "env_steps_per_s": round(r["env"], 1),
        "env_signals_steps_per_s": round(r["env_signals"], 1),
        "rollout_steps_per_s": round(r["per_step"], 1),
        "rollout_chunked_steps_per_s": round(r["chunked"], 1),
        "ratio": round(r["env"] / r["per_step"], 3),
        "ratio_signals": round(r["env_signals"] / r["per_step"], 3),
        "ratio_chunked": round(r["env"] / r["chunked"], 3),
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
