"""Trials of a controller on a task's env (``EnvConfig.task``): nail placements, per-trial metrics, mean +- 95 % CI.

A *trial* is one episode of one environment with the nail at one placement.  Placements are
drawn from the seed alone (uniform over the environment's nail region), so every method meets
the same nails for the same seed.  Trials run in batches of ``envs`` parallel environments,
each environment playing exactly one episode (its later auto-reset episodes are ignored).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, Sequence

import numpy as np
from scipy import stats

from hmamp.baselines.dppcp import DPPCPController
from hmamp.errors import UserError
from hmamp.eval import metrics
from hmamp.eval.methods import LEARNED_METHODS, METHODS
from hmamp.motion.clip import authors_angles, reference_clips, robot_clip_keypoints
from hmamp.motion.features import HEAD, PIVOT, strike_plane_rotation
from hmamp.progress import bar
from hmamp.tasks.hammer.blows import CONTACT_FORCE
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks import env_class, make_env

DATA_DIR = Path(__file__).resolve().parents[1] / "data"
SHIPPED_POLICIES = {m: f"runs/{m}/policy.pt" for m in LEARNED_METHODS}
BEST_POLICY = "policy_best.pt"  # the best of a run's looks (hmamp.eval.looks)
FORCE_WINDOW = 10  # control steps before the knock kept in the force trace

# (key, label, unit, scale for display); every metric of metrics.TrialMetrics, in table order.
METRIC_ROWS = (
    ("success", "success rate", "%", 100.0),
    ("impact_impulse", "impact impulse (the blow)", "N*s", 1.0),
    ("pressing_impulse", "pressing impulse after it", "N*s", 1.0),
    ("contact_impulse", "contact impulse (<=20 ms)", "N*s", 1.0),
    ("peak_force", "peak nail force", "N", 1.0),
    ("impact_duration", "impact duration", "ms", 1000.0),
    ("contact_duration", "contact duration", "ms", 1000.0),
    ("impact_momentum", "head momentum at contact", "N*s", 1.0),
    ("struck_mass", "struck mass I_impact / v", "kg", 1.0),
    ("depth_per_blow", "nail depth per blow", "mm", 1000.0),
    ("arm_energy_positive", "positive work to knock", "J", 1.0),
    ("arm_energy", "absolute work to knock", "J", 1.0),
    ("arm_energy_signed", "signed work to knock", "J", 1.0),
    ("potential_change", "arm potential energy change", "J", 1.0),
    ("kinetic_at_contact", "arm kinetic energy at contact", "J", 1.0),
    ("efficiency", "efficiency I_impact/E_positive", "s/m", 1.0),
    ("efficiency_abs", "efficiency I_impact/E_abs", "s/m", 1.0),
    ("efficiency_signed", "efficiency I_impact/E_signed", "s/m", 1.0),
    ("impact_speed", "head speed at contact", "m/s", 1.0),
    ("impact_joint_speed", "top joint speed at contact", "% lim", 100.0),
    ("vertical_ratio", "vertical force ratio", "", 1.0),
    ("frechet", "Frechet distance to human", "m", 1.0),
    ("frechet_floor", "its floor from the start", "m", 1.0),
    ("arm_frechet", "arm-angle Frechet to human", "rad", 1.0),
    ("time_to_knock", "time to knock", "s", 1.0),
    ("nail_depth", "nail depth driven", "mm", 1000.0),
    ("peak_torque", "peak joint torque", "N*m", 1.0),
    ("backswing", "backswing rate", "%", 100.0),
    ("head_rise", "max head rise", "m", 1.0),
)
# shown with their trial counts: defined only where the head touched (or the signal exists)
COUNTED = ("efficiency_signed", "vertical_ratio", "frechet", "frechet_floor", "arm_frechet", "time_to_knock")


class Controller(Protocol):
    def reset(self, env) -> None: ...

    def act(self, obs: np.ndarray, env) -> np.ndarray: ...


class PolicyController:
    """A learned policy as a controller: the deterministic mean action of ``policy.act``."""

    def __init__(self, policy) -> None:
        self.policy = policy

    def reset(self, env) -> None:
        pass

    def act(self, obs: np.ndarray, env) -> np.ndarray:
        return self.policy.act(obs)


@dataclass
class Trial:
    """One evaluated episode: where the nail stood, its metrics, and the traces for the report."""

    index: int
    placement: tuple[float, float]  # the env's PLACEMENT (the hammer's: nail x, y), m
    metrics: metrics.TrialMetrics
    head_path: np.ndarray  # (K, 3) m, strike-plane frame relative to the nail head, start -> knock
    force_t: np.ndarray  # (W,) s, end of each step relative to the knock step's end (0 = knock)
    force_mean: np.ndarray  # (W, 3) N, step-mean nail force (impulse / dt)
    force_peak: np.ndarray  # (W,) N, peak nail force within each step
    blow_t: np.ndarray  # (S,) s, physics substeps relative to the blow's first contact substep (0)
    blow_force: np.ndarray  # (S,) N, |F| on the nail at those substeps

    def trace(self) -> dict[str, Any]:
        return {
            "head_path": np.round(self.head_path, 5).tolist(),
            "force_t": np.round(self.force_t, 5).tolist(),
            "force_mean": np.round(self.force_mean, 3).tolist(),
            "force_peak": np.round(self.force_peak, 3).tolist(),
            "blow_t": np.round(self.blow_t, 5).tolist(),
            "blow_force": np.round(self.blow_force, 2).tolist(),
            "impact_duration": _clean({"s": self.metrics.impact_duration})["s"],  # s; null if unknown
        }


def find_policy_file(run_dir: str | Path) -> Path:
    """The policy inside a run folder: the looks' pick (``policy_best.pt``, ``hmamp.eval.looks``),
    else ``policy.pt``, else the newest ``*.pt`` found below it."""
    run = Path(run_dir)
    if not run.is_dir():
        raise UserError("run folder not found", str(run))
    for name in (BEST_POLICY, "policy.pt"):
        if (run / name).is_file():
            return run / name
    found = sorted(run.rglob("*.pt"), key=lambda p: p.stat().st_mtime, reverse=True)
    policies = [p for p in found if p.name == "policy.pt"]
    if policies:
        return policies[0]
    if found:
        return found[0]
    raise UserError("run folder holds no policy.pt or checkpoint", str(run))


def load_policy_file(path: Path, obs_layout) -> Any:
    """A policy from ``policy.pt`` or from a training checkpoint, refused on another obs layout."""
    # torch: lazy, so that hmamp deploy --json (hmamp.deploy.report_doc) reads this module without torch
    from hmamp.learn.checkpoint import load_torch
    from hmamp.learn.policy import load_policy, policy_from_checkpoint

    kind = load_torch(path, "policy").get("format")
    if kind == "hmamp-checkpoint":
        return policy_from_checkpoint(path, obs_layout)
    return load_policy(path, obs_layout=obs_layout)


def make_controller(method: str, env_obs_layout, run: str | None = None, policy: str | None = None):
    """``(controller, source)``: the DPPCP planner, or a learned policy from --policy / --run / shipped."""
    if method not in METHODS:
        raise UserError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}", "--method")
    if method == "dppcp":
        if run or policy:
            raise UserError("dppcp plans its path and loads no policy", "--run/--policy")
        return DPPCPController(), "planner (no learning)"
    if policy:
        path = Path(policy)
    elif run:
        path = find_policy_file(run)
    else:
        path = DATA_DIR / SHIPPED_POLICIES[method]
        if not path.is_file():
            raise UserError(f"no shipped {method} policy; pass --run DIR or --policy FILE", str(path))
    return PolicyController(load_policy_file(path, env_obs_layout)), str(path)


ACTION_SETTINGS = ("action_mode", "action_scale", "action_clip", "head_speed", "turn_rate", "null_gain")


def with_policy_actions(env_cfg, controller, arm: str | None = None, task: str | None = None):
    """``env_cfg`` with the task, the arm and the action mapping a learned policy was trained with
    (from its saved training config): a policy's actions mean nothing under another mapping, on
    another arm or at another task. ``arm`` (``EnvConfig.arm``) and ``task`` are the ones asked
    for; a policy trained on another is refused. A planner (no saved config) runs on ``arm`` (the
    Gen3 when it is None) at ``task`` (the hammer when it is None)."""
    policy = getattr(controller, "policy", None)
    trained = (getattr(policy, "config", None) or {}).get("env") or {}
    changes = {k: trained[k] for k in ACTION_SETTINGS if k in trained}
    for key, asked, default, flag in (("arm", arm, "gen3", "--arm"), ("task", task, "hammer", "--task")):
        was = trained.get(key, default) if policy is not None else None
        if asked is not None and was is not None and asked != was:
            raise UserError(f"the policy was trained with {key} {was}, not {asked}", flag)
        changes[key] = asked or was or default
    return dataclasses.replace(env_cfg, **changes)


def setup_controller(method: str, env_cfg, run: str | None = None, policy: str | None = None, arm: str | None = None,
                     task: str | None = None):
    """``(controller, source, env_cfg)``: :func:`make_controller`, with ``env_cfg`` given the
    learned policy's action mapping and the policy refused if its observation layout differs."""
    from hmamp.learn.checkpoint import check_layout  # torch: lazy, as in load_policy_file

    controller, source = make_controller(method, None, run, policy)
    env_cfg = with_policy_actions(env_cfg, controller, arm, task)
    if isinstance(controller, PolicyController):
        layout = make_env(dataclasses.replace(env_cfg, num_envs=1)).obs_layout
        check_layout(controller.policy.obs_layout, layout, source)
    return controller, source, env_cfg


def eval_env_config(num_envs: int, clean: bool, backend: str = "cpu"):
    """The evaluation env: the default :class:`EnvConfig` (randomisation and observation noise on
    as in training), or with both off when ``clean``; physics on ``backend`` ("cpu" or "warp")."""
    cfg = dataclasses.replace(EnvConfig(), num_envs=num_envs, backend=backend)
    if clean:
        cfg = dataclasses.replace(cfg, randomize=False, obs_noise=False)
    return cfg


def nail_placements(env_cfg, n: int, seed: int) -> np.ndarray:
    """``(n, 2)`` nail placements of the task of ``env_cfg`` (its env's ``placements``), from ``seed`` only."""
    return env_class(env_cfg.task).placements(env_cfg, n, seed)


def human_reference(paths: Sequence[str | Path] | None, upswing_height: float = 0.0) -> tuple[list, list]:
    """The human clips' head paths to the strike (strike-plane frame, relative to the strike point,
    m) and their 9 arm and tool angles (rad, :meth:`hmamp.motion.clip.Clip.angle_path_to_strike`),
    each from where its wind-up first reaches ``upswing_height`` m (0: from the clip's first frame;
    :meth:`hmamp.motion.clip.Clip.from_upswing_height`), from one reading of the clips."""
    clips = reference_clips(paths or [], upswing_height)
    return [c.head_path_to_strike() for c in clips], [c.angle_path_to_strike() for c in clips]


def robot_angle_path(keypoints: np.ndarray, stop: int, rotation: np.ndarray) -> np.ndarray:
    """The robot's 9 arm and tool angles (rad) over ``keypoints (T + 1, 7, 3)`` (the start, then
    every step) up to step ``stop``, in the strike-plane frame ``rotation``."""
    kp = robot_clip_keypoints(keypoints[: stop + 1]) @ np.asarray(rotation).T
    return authors_angles(kp) * math.pi


def force_trace(sig: dict[str, np.ndarray], span, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per control step up to ``FORCE_WINDOW`` steps before the knock to the contact's end: the
    time to the knock step's end (s), the step-mean force (N, 3) and the step's peak force (N)."""
    end = len(sig["peak_force"]) if span is None else span[1]
    knock = end - 1 if span is None else span[0]
    lo = max(0, knock - FORCE_WINDOW)
    steps = np.arange(lo, end)
    return (steps - knock) * dt, sig["impulse"][lo:end] / dt, sig["peak_force"][lo:end]


def blow_trace(sig: dict[str, np.ndarray], span, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The nail force at every physics substep from the step before the knock to the trial's end:
    ``(t, |F|)``, t in s relative to the first contact substep of the knock step; empty without a
    knock or without the substep signal."""
    if span is None or "force_trace" not in sig:
        return np.zeros(0), np.zeros(0)
    trace = np.asarray(sig["force_trace"], np.float64)
    nsub = trace.shape[1]
    lo = max(0, span[0] - 1)
    first = span[0] * nsub + int(np.argmax(trace[span[0]] > CONTACT_FORCE))
    t = (np.arange(lo * nsub, trace.shape[0] * nsub) - first + 1) * dt / nsub  # each substep's end
    return t, trace[lo:].reshape(-1)


def run_trials(
    controller: Controller,
    env_cfg,
    placements: np.ndarray,
    seed: int,
    human_paths: Sequence[np.ndarray],
    show_progress: bool = True,
    desc: str = "evaluate",
    human_angles: Sequence[np.ndarray] = (),
) -> list[Trial]:
    """Play one episode per placement, ``env_cfg.num_envs`` at a time; the metrics of each
    (the arm-angle Frechet distance against ``human_angles``, :func:`human_reference`)."""
    n_env = int(env_cfg.num_envs)
    env = make_env(env_cfg, seed=seed)
    dt = float(env_cfg.control_dt)
    steps = int(env_cfg.episode_steps)
    trials: list[Trial] = []
    mechanics = metrics.ArmMechanics(env.model)
    with bar(len(placements), desc, unit="trial", disable=not show_progress) as pbar:
        for b0 in range(0, len(placements), n_env):
            batch = placements[b0 : b0 + n_env]
            nb = len(batch)
            xy = np.concatenate([batch, np.repeat(batch[-1:], n_env - nb, axis=0)])  # pad the last batch
            obs = env.reset(seed=seed + b0, placement=xy)
            controller.reset(env)
            kp0 = env.keypoints()
            target = env.targets()
            rot = strike_plane_rotation(kp0[:, PIVOT], target, env.target_axis)
            head0 = kp0[:, HEAD].copy()
            start_q, start_qd = env.backend.qpos[:, :7].copy(), env.backend.qvel[:, :7].copy()
            rec: dict[str, list[np.ndarray]] = {}
            keypoints = [kp0]
            alive = np.ones(n_env, dtype=bool)
            length = np.full(n_env, steps, dtype=np.int64)
            success = np.zeros(n_env, dtype=bool)
            for t in range(steps):
                obs, _, terminated, truncated, info = env.step(controller.act(obs, env))
                for k, v in info["signals"].items():
                    rec.setdefault(k, []).append(np.array(v, copy=True))
                keypoints.append(np.array(info["keypoints"], copy=True))
                done = (np.asarray(terminated) | np.asarray(truncated)) & alive
                success |= np.asarray(info["success"], dtype=bool) & alive
                length[done] = t + 1
                alive &= ~done
                if not alive[:nb].any():
                    break
            arrays = {k: np.stack(v, axis=1) for k, v in rec.items()}  # (n_env, T, ...)
            kps = np.stack(keypoints, axis=1)  # (n_env, T + 1, 7, 3)
            for i in range(nb):
                sig = {k: v[i, : length[i]].astype(np.float64) for k, v in arrays.items()}
                m, path, span = metrics.trial_metrics(sig, success[i], dt, head0[i], rot[i], target[i], human_paths)
                if span is not None and human_angles:
                    m.arm_frechet = metrics.mean_frechet(robot_angle_path(kps[i], span[0] + 1, rot[i]), human_angles)
                m.potential_change, m.kinetic_at_contact = metrics.energy_to_knock(
                    mechanics, (start_q[i], start_qd[i]), sig["qpos"], sig["qvel"], span)
                ft, fm, fp = force_trace(sig, span, dt)
                bt, bf = blow_trace(sig, span, dt)
                trials.append(Trial(b0 + i, (float(batch[i, 0]), float(batch[i, 1])), m, path, ft, fm, fp, bt, bf))
            pbar.update(nb)
    return trials


def mean_ci(values: Sequence[float], confidence: float = 0.95) -> dict[str, float]:
    """Mean and half-width of the Student-t confidence interval over the finite values."""
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return {"mean": float("nan"), "ci95": float("nan"), "n": 0}
    if n == 1:
        return {"mean": float(x[0]), "ci95": float("nan"), "n": 1}
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return {"mean": float(x.mean()), "ci95": half, "n": n}


def summarize(trials: Sequence[Trial]) -> dict[str, dict[str, float]]:
    """``metric -> {mean, ci95, n}`` over the trials (NaN-valued trials left out of that metric)."""
    return {key: mean_ci([float(getattr(t.metrics, key)) for t in trials]) for key, *_ in METRIC_ROWS}


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "-"
    a = abs(v)
    return f"{v:.3g}" if a < 1000 else f"{v:.0f}"


def format_table(summaries: dict[str, dict[str, dict[str, float]]]) -> str:
    """Plain-text table: one row per metric, one column ``mean +- ci95`` per method."""
    methods = list(summaries)
    rows = [["metric", "unit", *methods]]
    for key, label, unit, scale in METRIC_ROWS:
        cells = []
        for m in methods:
            s = summaries[m].get(key, {"mean": None, "ci95": None, "n": 0})
            mean, half = (float("nan") if s[k] is None else s[k] for k in ("mean", "ci95"))  # null in JSON
            ci = f" ± {_fmt(half * scale)}" if math.isfinite(half) else ""
            cells.append(f"{_fmt(mean * scale)}{ci}" + (f" (n={s['n']})" if key in COUNTED else ""))
        rows.append([label, unit, *cells])
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def env_summary(env_cfg) -> dict[str, Any]:
    """The evaluation environment's settings that matter for reading the numbers."""
    keys = ("task", "num_envs", "episode_steps", "control_dt", "timestep", "arm", "randomize", "obs_noise") + ACTION_SETTINGS
    return {k: getattr(env_cfg, k) for k in keys if hasattr(env_cfg, k)}


def result_dict(
    method: str, source: str, seed: int, env_cfg, trials: Sequence[Trial], human_paths: Sequence[np.ndarray] = ()
) -> dict[str, Any]:
    """The JSON document of one evaluation (what ``hmamp report --eval`` reads); ``env_cfg`` an
    :class:`EnvConfig` or a dict of the settings to record. Undefined values are null."""
    return {
        "format": "hmamp-eval",
        "version": 1,
        "method": method,
        "source": source,
        "seed": seed,
        "trials": len(trials),
        "env": dict(env_cfg) if isinstance(env_cfg, dict) else env_summary(env_cfg),
        "units": {key: unit for key, _, unit, _ in METRIC_ROWS},
        "summary": {k: _clean(v) for k, v in summarize(trials).items()},
        "per_trial": [{"trial": t.index, **dict(zip(placement_names(env_cfg), t.placement)), **_clean(t.metrics.as_dict())}
                      for t in trials],
        "traces": [t.trace() for t in trials],
        "human_paths": [np.round(np.asarray(h), 5).tolist() for h in human_paths],
    }


def _clean(d: dict[str, Any]) -> dict[str, Any]:
    """JSON has no NaN: undefined metrics become null."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def placement_names(env_cfg) -> tuple[str, str]:
    """What a placement's two numbers are in the task of ``env_cfg`` (an EnvConfig or its dict)."""
    task = env_cfg.get("task", "hammer") if isinstance(env_cfg, dict) else env_cfg.task
    return env_class(task).PLACEMENT


def csv_text(trials: Sequence[Trial], env_cfg) -> str:
    """Per-trial CSV (SI units; empty cell where a metric is undefined)."""
    buf = io.StringIO()
    names = [f.name for f in dataclasses.fields(metrics.TrialMetrics)]
    w = csv.writer(buf)
    w.writerow(["trial", *placement_names(env_cfg), *names])
    for t in trials:
        d = t.metrics.as_dict()
        w.writerow([t.index, f"{t.placement[0]:.5f}", f"{t.placement[1]:.5f}", *("" if isinstance(d[k], float) and not math.isfinite(d[k]) else d[k] for k in names)])
    return buf.getvalue()
