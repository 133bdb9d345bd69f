"""The sim trials as an ``hmamp-eval`` document, so ``hmamp report --eval deploy.json`` plots them.

The metrics are hmamp.eval's own (:func:`hmamp.eval.metrics.trial_metrics`), computed from the
sim robot's per-period signals (measured in the robot process, not in the loop). This module is
the deploy package's only reader of hmamp.eval's document format.
"""

from __future__ import annotations

import numpy as np

FORCE_WINDOW = 10  # control periods before the knock kept in the force trace (as hmamp evaluate)


def _pivot_at_home(home) -> np.ndarray:
    import mujoco

    from hmamp.sim.scene import load_model

    model = load_model()
    data = mujoco.MjData(model)
    data.qpos[:7] = home
    mujoco.mj_kinematics(model, data)
    return data.site_xpos[model.site("kp_pivot").id].copy()


def eval_document(doc: dict, traces: list[dict], meta: dict, source: str) -> dict:
    from hmamp.eval import metrics
    from hmamp.eval.evaluate import METRIC_ROWS, _clean, mean_ci
    from hmamp.motion.features import strike_plane_rotation

    dt = float(meta["control"]["dt_s"])
    pivot = _pivot_at_home(np.asarray(meta["home_qpos"]))
    per_trial, out_traces, all_m = [], [], []
    for rec, tr in zip(doc["per_trial"], traces):
        sig = {k: np.asarray(v, float) for k, v in tr["robot_signals"].items()}
        if not sig:
            continue
        nail = np.array([rec["nail_x"], rec["nail_y"], meta["scene"]["nail_head_z_m"]])
        head0 = sig["head_pos"][0] if len(sig["head_pos"]) else nail
        rot = strike_plane_rotation(pivot, nail)
        m, path, span = metrics.trial_metrics(sig, rec["success"], dt, head0, rot, nail, ())
        all_m.append(m)
        end = len(sig["peak_force"]) if span is None else span[1]
        knock = end - 1 if span is None else span[0]
        lo = max(0, knock - FORCE_WINDOW)
        steps = np.arange(lo, end)
        out_traces.append({"head_path": np.round(path, 5).tolist(), "force_t": np.round((steps - knock) * dt, 5).tolist(),
                           "force_mean": np.round(sig["impulse"][lo:end] / dt, 3).tolist(),
                           "force_peak": np.round(sig["peak_force"][lo:end], 3).tolist()})
        per_trial.append({"trial": rec["trial"], "nail_x": rec["nail_x"], "nail_y": rec["nail_y"], **_clean(m.as_dict())})
    summary = {key: mean_ci([float(getattr(m, key)) for m in all_m]) for key, *_ in METRIC_ROWS}
    return {
        "format": "hmamp-eval", "version": 1, "method": "deploy-sim", "source": str(source), "seed": doc["seed"],
        "trials": len(per_trial), "env": {"robot": "sim (own process, perturbed)" if doc["perturbed"] else "sim (own process)",
                                          "control_dt": dt},
        "units": {key: unit for key, _, unit, _ in METRIC_ROWS}, "summary": summary, "per_trial": per_trial,
        "traces": out_traces, "human_paths": [],
    }
