"""Table I on one arm (not a test): HMAMP and RL-noAMP runs (one per seed) and DPPCP, evaluated on
the same nails, each metric's mean over a method's seeds with the ratio to DPPCP beside the
paper's ratio (SPEC 8).

Each run is evaluated as ``hmamp evaluate --run DIR`` does (its kept look, ``policy_best.pt``,
else ``policy.pt``), on ``--trials`` nails of ``--seed``, on the arm the runs were trained on
(``env.arm``; DPPCP plans within that arm's limits). The blow's rows are over the trials that
knocked (the paper's policies all knock; a trial without a knock has no blow), the rates over all.
A method's cell is the mean of its seeds' means, ``± half the range`` of those seeds' means where
there are several.

    python benchmarks/table_one.py --arm unlimited --hmamp runs/u_h61 runs/u_h62 runs/u_h63 \\
        --rl-noamp runs/u_r61 runs/u_r62 runs/u_r63 --trials 100 --seed 17 \\
        --reference ../shared/datasets/hammer_motions --json runs/table_unlimited.json
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from hmamp.errors import UserError
from hmamp.eval import evaluate as ev
from hmamp.fileio import write_json
from hmamp.motion.clip import ARM_START_HEIGHT
from hmamp.sim.env_config import ARMS

# the authors' Table I (SPEC 8): knock impulse, energy efficiency, vertical force ratio, Frechet
PAPER = {"hmamp": (4238, 1.56, 0.99, 0.29), "dppcp": (2351, 1.34, 0.99, 0.88), "rl-noamp": (2507, 1.26, 0.91, 1.36)}
OVER_ALL_TRIALS = ("success", "backswing", "head_rise")  # the other rows: over the trials that knocked
# (metric key, label, unit, scale, the row of PAPER it is set beside or None)
ROWS = (
    ("success", "knock success", "%", 100.0, None),
    ("impact_impulse", "impact impulse (the blow)", "N*s", 1.0, 0),
    ("contact_impulse", "contact impulse (<=20 ms)", "N*s", 1.0, 0),
    ("peak_force", "peak nail force", "N", 1.0, None),
    ("depth_per_blow", "nail depth per blow", "mm", 1000.0, None),
    ("impact_speed", "head speed at contact", "m/s", 1.0, None),
    ("efficiency", "efficiency I_impact/E_positive", "s/m", 1.0, 1),
    ("efficiency_abs", "efficiency I_impact/E_abs", "s/m", 1.0, 1),
    ("vertical_ratio", "vertical force ratio", "", 1.0, 2),
    ("frechet", "Frechet distance to human", "m", 1.0, 3),
    ("backswing", "backswing rate", "%", 100.0, None),
    ("head_rise", "max head rise", "m", 1.0, None),
)


def evaluate_one(method: str, run: str | None, arm: str, args, humans, angles) -> dict:
    """One evaluation's summary (``metric -> {mean, ci95, n}``) as ``hmamp evaluate`` computes it,
    the blow's metrics over the trials that knocked."""
    env_cfg = ev.eval_env_config(min(args.envs, args.trials), clean=False)
    controller, _, env_cfg = ev.setup_controller(method, env_cfg, run, arm=arm)
    placements = ev.nail_placements(env_cfg, args.trials, args.seed)
    trials = ev.run_trials(controller, env_cfg, placements, args.seed, humans, desc=f"{method} {run or ''}",
                           human_angles=angles)
    every, knocks = ev.summarize(trials), ev.summarize([t for t in trials if t.metrics.success])
    return {key: (every if key in OVER_ALL_TRIALS else knocks)[key] for key in every}


def across_seeds(summaries: list[dict], key: str) -> tuple[float, float]:
    """Mean over the seeds' means of ``key`` and half their range (NaN where none is defined)."""
    means = [s[key]["mean"] for s in summaries if s[key]["mean"] is not None and math.isfinite(s[key]["mean"])]
    if not means:
        return math.nan, math.nan
    return float(np.mean(means)), float((max(means) - min(means)) / 2) if len(means) > 1 else math.nan


def fmt(v: float, spread: float = math.nan) -> str:
    if not math.isfinite(v):
        return "-"
    text = f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return text + (f" ± {spread:.2g}" if math.isfinite(spread) else "")


def table(results: dict[str, list[dict]]) -> str:
    """The markdown table: one column per method, HMAMP's and RL-noAMP's ratio to DPPCP, the paper's."""
    head = ["metric", "unit", *results, "HMAMP / DPPCP", "paper", "RL-noAMP / DPPCP", "paper"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, label, unit, scale, row in ROWS:
        cells = {m: across_seeds(s, key) for m, s in results.items()}
        d = cells["dppcp"][0]
        ratio = lambda m: f"{cells[m][0] / d:.2f}x" if math.isfinite(d) and d != 0 and math.isfinite(cells[m][0]) else "-"  # noqa: E731
        paper = lambda m: "" if row is None else f"{PAPER[m][row] / PAPER['dppcp'][row]:.2f}x"  # noqa: E731
        lines.append("| " + " | ".join([label, unit, *(fmt(v * scale, s * scale) for v, s in cells.values()),
                                        ratio("hmamp"), paper("hmamp"), ratio("rl-noamp"), paper("rl-noamp")]) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--arm", choices=ARMS, required=True, help="the arm the runs were trained on (env.arm)")
    p.add_argument("--hmamp", nargs="+", required=True, metavar="RUN", help="HMAMP run folders, one per seed")
    p.add_argument("--rl-noamp", nargs="+", required=True, metavar="RUN", help="RL-noAMP run folders, one per seed")
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--seed", type=int, default=17, help="the nails' seed")
    p.add_argument("--envs", type=int, default=50)
    p.add_argument("--reference", nargs="+", metavar="PATH", help="human clips for the Frechet distances")
    p.add_argument("--json", metavar="PATH", help="write every evaluation's summary and the table")
    args = p.parse_args(argv)
    try:
        humans, angles = ev.human_reference(args.reference, ARM_START_HEIGHT)
        results = {"hmamp": [evaluate_one("hmamp", r, args.arm, args, humans, angles) for r in args.hmamp],
                   "dppcp": [evaluate_one("dppcp", None, args.arm, args, humans, angles)],
                   "rl-noamp": [evaluate_one("rl-noamp", r, args.arm, args, humans, angles) for r in args.rl_noamp]}
    except UserError as e:
        print(f"hmamp: error: {e}", file=sys.stderr)
        return 2
    text = table(results)
    print(f"Table I, arm {args.arm}: {args.trials} nails of seed {args.seed}; HMAMP {len(args.hmamp)} seeds, "
          f"RL-noAMP {len(args.rl_noamp)} seeds (mean ± half range of the seeds' means)\n")
    print(text)
    for m in ("hmamp", "rl-noamp"):
        runs = args.hmamp if m == "hmamp" else args.rl_noamp
        for run, s in zip(runs, results[m]):
            print(f"{m} {run}: knocks {100 * s['success']['mean']:.0f} %, backswing {100 * s['backswing']['mean']:.0f} %, "
                  f"impact impulse {fmt(s['impact_impulse']['mean'])} N*s, head speed {fmt(s['impact_speed']['mean'])} m/s")
    if args.json:
        write_json(args.json, {"arm": args.arm, "trials": args.trials, "seed": args.seed,
                               "runs": {"hmamp": args.hmamp, "rl-noamp": args.rl_noamp}, "results": results, "table": text})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
