"""``hmamp deploy --robot sim --trials N``: N strikes through the whole stack on the perturbed sim robot.

Each trial gets a fresh nail placement (uniform over the sidecar's nail region, from the seed)
and a fresh perturbation. Success, backswing and impulse are measured at the robot side (the
sim robot's own physics signals, the same per-period signals HammerEnv gives evaluation), as
are the limit violations; the loop's timing is the loop's own.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from hmamp.deploy.actions import ActionMap
from hmamp.deploy.limits import VELOCITY_FRACTION, SafetyLimits
from hmamp.deploy.loop import Operator, request_realtime, run_episode, timing_summary
from hmamp.deploy.robot import check_compatible
from hmamp.deploy.safety import SafetyLayer
from hmamp.deploy.sim_client import SimRobot
from hmamp.deploy.watchdog import Watchdog
from hmamp.eval.metrics import BACKSWING_RISE
from hmamp.sim.observation import EncoderObservation
from hmamp.tasks.hammer.scene import load_model


def placements(meta: dict, n: int, seed: int) -> np.ndarray:
    (x0, x1), (y0, y1) = meta["scene"]["nail_x_m"], meta["scene"]["nail_y_m"]
    rng = np.random.default_rng([seed, 0x4445504C])  # "DEPL"
    u = rng.uniform(size=(n, 2))  # row i does not depend on n
    return np.column_stack([x0 + (x1 - x0) * u[:, 0], y0 + (y1 - y0) * u[:, 1]])


def trial_record(i: int, xy, perturbation: dict, ep, rob: dict) -> dict:
    """One trial's robot-side outcome and the loop's view of it (plain data)."""
    sig = {k: np.asarray(v, float) for k, v in rob["signals"].items()}
    head0 = np.asarray(rob["head_start"])
    peak = sig.get("peak_force", np.zeros(0))
    knock_step = int(np.argmax(peak >= 20.0)) if (peak >= 20.0).any() else None
    upto = len(peak) if knock_step is None else knock_step + 1
    rise = float(sig["head_pos"][:upto, 2].max() - head0[2]) if upto else 0.0
    v = rob["violations"]
    contacts = sum(n for k, n in v.items() if k.startswith("contact_"))
    limit = v["position"] + v["velocity"] + v["torque"]
    impulse = 0.0
    if knock_step is not None:
        stop = knock_step
        while stop < len(peak) and peak[stop] > 1.0:
            stop += 1
        impulse = float(np.linalg.norm(sig["impulse"][knock_step:stop].sum(axis=0)))
    return {
        "trial": i, "nail_x": float(xy[0]), "nail_y": float(xy[1]), "perturbation": perturbation,
        "success": bool(rob["knocked"] and contacts == 0), "knocked": bool(rob["knocked"]),
        "backswing": rise >= BACKSWING_RISE, "head_rise_m": rise, "knock_impulse_Ns": impulse,
        "time_to_knock_s": rob["knock_time"], "limit_violations": limit, "collisions": contacts,
        "violations": v, "impact_violations": rob["impact_violations"],
        "impact_limit_violations": sum(rob["impact_violations"].values()), "worst": rob["worst"],
        "contacts_after_knock": sum(rob["impact_contacts"].values()), "stop_reason": ep.stop_reason,
        "safety_events": len([e for e in ep.events if e["kind"] != "stop"]), "events": ep.events[:20],
        "sim_overruns": rob.get("overruns", 0), "deadline_misses": ep.deadline_misses,
    }


def trials_summary(records: list[dict], timing: dict) -> dict:
    """The totals over trial records (:func:`trial_record`) and the loop's ``timing``."""
    k = max(len(records), 1)
    return {
        "knock_rate": sum(r["success"] for r in records) / k,
        "backswing_rate": sum(r["backswing"] for r in records) / k,
        "knock_impulse_Ns_mean": float(np.mean([r["knock_impulse_Ns"] for r in records if r["knocked"]] or [np.nan])),
        "limit_violations": sum(r["limit_violations"] for r in records),
        "impact_limit_violations": sum(r["impact_limit_violations"] for r in records),
        "collisions": sum(r["collisions"] for r in records),
        "worst_velocity_ratio": max((r["worst"]["velocity_ratio"] for r in records), default=float("nan")),
        "worst_torque_ratio": max((r["worst"]["torque_ratio"] for r in records), default=float("nan")),
        "worst_velocity_ratio_impact": max((r["worst"]["velocity_ratio_impact"] for r in records), default=float("nan")),
        "safety_events": sum(r["safety_events"] for r in records),
        "sim_overruns": sum(r["sim_overruns"] for r in records),
        **timing,
    }


def run_sim_trials(policy, meta: dict, n: int, seed: int, dry_run: bool = False, perturb: bool = True,
                   log=print, keep_traces: bool = True, velocity_fraction: float = VELOCITY_FRACTION, nail=None,
                   realtime: bool = False, only=None, observe: str = "reference") -> dict:
    """Run ``n`` trials (the nail at ``nail`` (x, y) m, else fresh placements); returns the summary
    document (trials, totals, timing, traces). ``only`` (trial indices) replays some of them."""
    model = load_model()
    ctl = meta["control"]
    observer = EncoderObservation(model, np.asarray(meta["home_qpos"]), int(ctl["episode_steps"]))
    action_map = ActionMap(meta, model)
    watchdog = Watchdog(float(ctl["dt_s"]), check_tracking=not dry_run)
    scheduling = request_realtime() if realtime else "normal scheduling"  # kept for the process
    robot = SimRobot(perturb=perturb, realtime=realtime)
    records, traces, periods, lateness, misses = [], [], [], [], 0
    try:
        check_compatible(meta, robot.info())
        with Operator() as op:
            xys = placements(meta, n, seed) if nail is None else np.tile(np.asarray(nail, float), (n, 1))
            for i, xy in enumerate(xys):
                if only is not None and i not in only:
                    continue  # replay chosen trials of a run: same placement, same perturbation
                pert = robot.reset(xy, seed * 100003 + i)
                time.sleep(0.05)  # let the arm settle at home and the state stream start
                limits = SafetyLimits.from_sidecar(meta, xy, velocity_fraction=velocity_fraction)
                safety = SafetyLayer(limits, model)
                nail = limits.nail.copy()
                ep = run_episode(robot, policy, action_map, safety, observer, nail, watchdog, int(ctl["episode_steps"]),
                                 float(ctl["knock_force_N"]), dry_run=dry_run, operator=op, observe=observe)
                rob = robot.episode()
                rec = trial_record(i, xy, pert, ep, rob)
                records.append(rec)
                periods += ep.periods
                lateness += ep.lateness
                misses += ep.deadline_misses
                if keep_traces:
                    traces.append({"trial": i, **ep.trace, "events": ep.events, "robot_signals": rob["signals"]})
                log(f"trial {i + 1}/{n}: nail ({xy[0]:.3f}, {xy[1]:.3f}) knock {rec['knocked']} backswing {rec['backswing']} "
                    f"rise {rec['head_rise_m']:.3f} m violations {rec['limit_violations']} collisions {rec['collisions']} "
                    f"latency {pert['latency_periods']} stop: {ep.stop_reason}")
                if op.stop_requested:
                    break
    finally:
        robot.stop()
        robot.close()
    timing = timing_summary(periods, lateness, float(ctl["dt_s"]), misses)
    return {
        "format": "hmamp-deploy", "version": 1, "robot": "sim", "dry_run": dry_run, "perturbed": perturb, "seed": seed,
        "trials": len(records), "scheduling": scheduling, "velocity_fraction": velocity_fraction,
        "observe": "reference" if dry_run else observe,
        "summary": trials_summary(records, timing),
        "per_trial": records,
        "traces": traces,
        "limits": SafetyLimits.from_sidecar(meta, (0.0, 0.0), velocity_fraction=velocity_fraction).describe(),
        "policy": SimpleNamespace(**meta["provenance"]).__dict__,
    }
