"""Where a training iteration's time goes (not a test): median seconds per phase and the ratio.

    python benchmarks/bench_iteration.py [--preset clone] [--iterations 40] [--set KEY=VALUE ...] [--json PATH]

Runs ``--iterations`` training iterations of a preset (after ``--warmup`` untimed ones) on the
published clips and prints the median seconds of each phase of an iteration: ``env.step``, the
rest of the rollout (policy and critic forward passes, discriminator windows and scoring,
returns), the discriminator update and the PPO update, with the training throughput against the
env-only throughput of the same iterations (the time-to-skill benchmark's ratio, goal >= 0.5).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hmamp import config as config_io
from hmamp.fileio import write_json
from hmamp.learn.presets import preset
from hmamp.learn.train import make_runner

MOTIONS = Path(__file__).resolve().parents[2] / "shared/datasets/hammer_motions"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="clone")
    p.add_argument("--motions", nargs="+", default=[str(MOTIONS)])
    p.add_argument("--iterations", type=int, default=40)
    p.add_argument("--warmup", type=int, default=5)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config overrides")
    p.add_argument("--json", help="write the figures here")
    args = p.parse_args(argv)

    cfg = config_io.override(preset(args.preset), args.set)
    cfg.motion.clips = list(args.motions)
    cfg.num_iterations = args.warmup + args.iterations
    runner = make_runner(cfg, progress=False)
    for _ in range(args.warmup):
        runner.step()
    rows = [runner.step() for _ in range(args.iterations)]
    col = {k: np.array([r.get(k, 0.0) for r in rows]) for k in
           ("time/env_s", "time/collect_s", "time/disc_s", "time/ppo_s", "time/iteration_s")}
    phases = {
        "env_step_s": col["time/env_s"],
        "rollout_rest_s": col["time/collect_s"] - col["time/env_s"],
        "disc_update_s": col["time/disc_s"],
        "ppo_update_s": col["time/ppo_s"],
        "iteration_s": col["time/iteration_s"],
    }
    samples = cfg.env.num_envs * cfg.num_steps_per_env
    report = {k: float(np.median(v)) for k, v in phases.items()}
    report["train_steps_per_s"] = samples * len(rows) / float(col["time/iteration_s"].sum())
    report["env_only_steps_per_s"] = samples * len(rows) / float(col["time/env_s"].sum())
    report["ratio"] = report["train_steps_per_s"] / report["env_only_steps_per_s"]
    print(f"{args.preset} {' '.join(args.set)}: {cfg.env.num_envs} envs x {cfg.num_steps_per_env} steps, "
          f"PPO {cfg.ppo.num_learning_epochs} epochs x {cfg.ppo.num_mini_batches} minibatches")
    for k in phases:
        share = report[k] / report["iteration_s"]
        print(f"  {k:16s} {report[k]:.3f} s  ({share:5.1%})")
    print(f"throughput: {report['train_steps_per_s']:.0f} env steps/s training, "
          f"{report['env_only_steps_per_s']:.0f} env-only (ratio {report['ratio']:.2f}, goal >= 0.5)")
    if args.json:
        write_json(args.json, {"preset": args.preset, "overrides": args.set, **report})
    return 0


if __name__ == "__main__":
    sys.exit(main())
