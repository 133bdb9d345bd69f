"""``hmamp demo``: the shipped policies against DPPCP, then the report.

Offline and CPU-only. The learned methods use the run folders shipped in ``hmamp/data/runs``:
``hmamp/`` (the motion prior alone, the paper's method), ``clone/`` (the clone accelerator,
beyond the paper) and ``rl-noamp/``, each with the exported ``policy.pt``, the run's
``config.yaml``, ``metrics.csv`` for the training curves and ``PROVENANCE.md`` with the command
and commit that made it. ``--train`` first retrains the three with ``hmamp train`` on the
built-in clip (:data:`TRAIN_PRESET`) into ``--runs-dir``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hmamp.eval import evaluate as ev
from hmamp.eval import looks
from hmamp.eval.report import check_report_folder, write_report
from hmamp.learn.config import rl_noamp
from hmamp.learn.presets import preset
from hmamp.learn.train import start_run

LEARNED = ev.LEARNED_METHODS
TRAIN_PRESET = {"hmamp": "prior", "clone": "clone", "rl-noamp": "clone"}  # rl-noamp: the clone recipe less the clips


def evaluate_method(method: str, args: argparse.Namespace, humans, angles, policy: str | None = None) -> dict:
    """Evaluate one method with the demo's settings; the ``hmamp evaluate --json`` document."""
    env_cfg = ev.eval_env_config(min(args.envs, args.trials), args.clean)
    controller, source, env_cfg = ev.setup_controller(method, env_cfg, policy=policy)
    placements = ev.nail_placements(env_cfg, args.trials, args.seed)
    trials = ev.run_trials(controller, env_cfg, placements, args.seed, humans, desc=f"demo {method}", human_angles=angles)
    return ev.result_dict(method, source, args.seed, env_cfg, trials, humans)


def train_runs(runs_dir: Path, iterations: int | None) -> dict[str, Path]:
    """Retrain the learned methods (:data:`TRAIN_PRESET`, built-in clip) into ``runs_dir/<method>``."""
    runs = {}
    for method in LEARNED:
        cfg = preset(TRAIN_PRESET[method])
        cfg = rl_noamp(cfg) if method == "rl-noamp" else cfg
        if iterations is not None:
            cfg.num_iterations = iterations
        out = runs_dir / method
        print(f"demo: training {method} into {out} ({cfg.num_iterations} iterations)")
        looks.train_with_looks(start_run(cfg, out), out)
        runs[method] = out
    return runs


def run_demo(args: argparse.Namespace) -> int:
    t0 = time.time()
    check_report_folder(Path(args.out))  # refuse a bad --out before any work
    if args.train:
        runs = train_runs(Path(args.runs_dir), args.iterations)
    else:
        runs = {m: ev.DATA_DIR / "runs" / m for m in LEARNED}
    humans, angles = ev.human_reference(args.reference, args.human_from)
    docs, notes = [], []
    for method in ev.METHODS:
        policy = None
        if method in runs:
            policy = str(ev.find_policy_file(runs[method]))  # the looks' pick where there is one
        docs.append(evaluate_method(method, args, humans, angles, policy=policy))
    print(ev.format_table({d["method"]: d["summary"] for d in docs}))
    write_report([runs[m] for m in LEARNED], args.out, evals=docs, notes=notes)
    print(f"demo: report written to {Path(args.out) / 'index.md'} in {time.time() - t0:.0f} s")
    return 0
