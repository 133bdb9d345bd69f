"""The sim trials as an ``hmamp-eval`` document, so ``hmamp report --eval deploy.json`` plots them.

The metrics are hmamp.eval's own (:func:`hmamp.eval.metrics.trial_metrics`), computed from the
sim robot's per-period signals (measured in the robot process, not in the loop), and the
document is :func:`hmamp.eval.evaluate.result_dict`'s. This module is the deploy package's only
reader of hmamp.eval's document format.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hmamp.eval import evaluate as ev
from hmamp.eval import metrics
from hmamp.motion.features import strike_plane_rotation
from hmamp.tasks.hammer.scene import load_model


def _pivot_at_home(home) -> np.ndarray:
    model = load_model()
    data = mujoco.MjData(model)
    data.qpos[:7] = home
    mujoco.mj_kinematics(model, data)
    return data.site_xpos[model.site("kp_pivot").id].copy()


def eval_document(doc: dict, traces: list[dict], meta: dict, source: str) -> dict:
    dt = float(meta["control"]["dt_s"])
    pivot = _pivot_at_home(np.asarray(meta["home_qpos"]))
    trials = []
    for rec, tr in zip(doc["per_trial"], traces):
        sig = {k: np.asarray(v, float) for k, v in tr["robot_signals"].items()}
        if not sig:
            continue
        nail = np.array([rec["nail_x"], rec["nail_y"], meta["scene"]["nail_head_z_m"]])
        head0 = sig["head_pos"][0] if len(sig["head_pos"]) else nail
        rot = strike_plane_rotation(pivot, nail)
        m, path, span = metrics.trial_metrics(sig, rec["success"], dt, head0, rot, nail, ())
        ft, fm, fp = ev.force_trace(sig, span, dt)
        bt, bf = ev.blow_trace(sig, span, dt)
        trials.append(ev.Trial(rec["trial"], (rec["nail_x"], rec["nail_y"]), m, path, ft, fm, fp, bt, bf))
    env = {"robot": "sim (own process, perturbed)" if doc["perturbed"] else "sim (own process)", "control_dt": dt}
    return ev.result_dict("deploy-sim", str(source), doc["seed"], env, trials)
