"""``hmamp demo``: the shipped policies against DPPCP and RL-noAMP, then the report.

Offline and CPU-only: the learned methods use the policies shipped in ``hmamp/data``
(``hmamp_policy.pt``, ``rl_noamp_policy.pt``); a method whose policy is not shipped is left
out of the table with a note.  ``--train`` retrains them first with ``hmamp train`` (its own
commands; the lead wires the presets).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from hmamp.errors import UserError
from hmamp.eval import evaluate as ev


def evaluate_method(method: str, args: argparse.Namespace, humans, policy: str | None = None) -> dict:
    """Evaluate one method with the demo's settings; the ``hmamp evaluate --json`` document."""
    from hmamp.eval.commands import eval_env_config
    from hmamp.sim.env import HammerEnv

    env_cfg = eval_env_config(min(args.envs, args.trials), args.clean)
    layout = HammerEnv(dataclasses.replace(env_cfg, num_envs=1)).obs_layout
    controller, source = ev.make_controller(method, layout, policy=policy)
    placements = ev.nail_placements(env_cfg, args.trials, args.seed)
    trials = ev.run_trials(controller, env_cfg, placements, args.seed, humans, desc=f"demo {method}")
    return ev.result_dict(method, source, args.seed, env_cfg, trials, humans)


def run_demo(args: argparse.Namespace) -> int:
    from hmamp.eval.report import write_report

    t0 = time.time()
    if getattr(args, "train", False):
        raise UserError("retraining from the demo is not wired yet; run hmamp train, then hmamp evaluate --run", "--train")
    humans = ev.human_head_paths(args.motions)
    docs, notes = [], []
    for method in ("hmamp", "rl-noamp", "dppcp"):
        shipped = ev.DATA_DIR / ev.SHIPPED_POLICIES[method] if method in ev.SHIPPED_POLICIES else None
        if shipped is not None and not shipped.is_file():
            notes.append(f"{method}: no shipped policy ({shipped.name}); left out.")
            print(f"demo: {notes[-1]}")
            continue
        docs.append(evaluate_method(method, args, humans))
    print(ev.format_table({d["method"]: d["summary"] for d in docs}))
    write_report([], args.out, evals=docs, notes=notes)
    print(f"demo: report written to {Path(args.out) / 'index.md'} in {time.time() - t0:.0f} s")
    return 0
