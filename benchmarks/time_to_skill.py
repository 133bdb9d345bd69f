"""Time-to-skill benchmark (not a test): wall-clock minutes of training until a human-like knock.

Trains a preset (default ``prior``, the motion prior alone) on the published clips and, every ``--eval-minutes`` of training
wall time, evaluates the deterministic policy on ``--trials`` fresh random nail positions (the
training environment settings: randomization, observation noise, speed limits). The skill is
reached when, over those trials,

* knock success >= 95 %,
* a human-like swing in >= 95 % of the trials: the head rises >= 0.15 m above its start height
  before the knock (``hmamp.eval.metrics.BACKSWING_RISE``),
* the head path's mean discrete Frechet distance to the human clips' paths, above its floor, is
  at most half that of an RL-noAMP run of the same budget (trained first, unless
  ``--baseline-frechet``): the same recipe without any use of the clips
  (``hmamp.learn.config.rl_noamp``; ``--baseline no-style``: the style reward removed only,
  everything else kept: the control of the prior). The floor (``frechet_floor``) is the distance
  from the arm's start to the clips' first points, which the discrete Frechet distance pairs: no
  path from the home pose scores below it (about 0.14 m; against one published clip half of
  RL-noAMP's distance is below it), so only the part above it tells a path's shape. Both
  methods start from the same home pose on the same nails; the raw ratio is printed too.

Evaluation time is not counted as training time. Also reports the training throughput (env steps/s
including updates) against the env-only throughput of the same run (goal >= 0.5).

    python benchmarks/time_to_skill.py --minutes 10 --out runs/time_to_skill --json runs/tts.json
    python benchmarks/time_to_skill.py --baseline no-style --set seed=2 ...   # the prior and its control
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from hmamp import config as config_io
from hmamp.errors import UserError
from hmamp.eval import evaluate as ev
from hmamp.eval.looks import SKILL_KNOCKS, knocks_with_swing, look
from hmamp.fileio import write_json
from hmamp.learn.config import rl_noamp, validate
from hmamp.learn.presets import preset
from hmamp.learn.runner import AMPRunner
from hmamp.learn.train import CONFIG_FILE, load_config, resume_run, start_run
from hmamp.motion.clip import ARM_START_HEIGHT

MOTIONS = Path(__file__).resolve().parents[2] / "shared/datasets/hammer_motions"
FRECHET_RATIO_GOAL = 0.5


def evaluate(runner: AMPRunner, out: Path, trials: int, seed: int, humans) -> dict[str, float]:
    """Export the current policy (``out/policy_itNNNNNN.pt``) and play ``trials`` episodes on fresh nails."""
    return look(runner, out / f"policy_it{runner.iteration:06d}.pt", trials, seed, humans)


def frechet_ratio(e: dict, baseline: float, baseline_floor: float | None) -> float:
    """A look's head-path Frechet above its floor over the baseline's above the same floor
    (``baseline_floor`` None: the look's own; NaN where either is undefined)."""
    floor = e["frechet_floor_m"]
    excess = baseline - (floor if baseline_floor is None else baseline_floor)
    return float((e["frechet_m"] - floor) / excess) if excess > 0 else float("nan")


def skilled(e: dict, baseline: float, baseline_floor: float | None) -> bool:
    """The whole skill at look ``e``: knocks and wind-up (:func:`hmamp.eval.looks.knocks_with_swing`)
    and the head path above its floor within half of the baseline's."""
    return knocks_with_swing(e) and frechet_ratio(e, baseline, baseline_floor) <= FRECHET_RATIO_GOAL


def train_and_evaluate(cfg, out: Path, minutes: float, eval_minutes: float, trials: int, seed: int, humans,
                       stop_when=None, label: str = "", resume: bool = False, env_steps: int = 0,
                       eval_every: int = 0) -> tuple[list[dict], dict[str, float]]:
    """Train until ``minutes`` of training wall time (and ``env_steps``, if > 0), evaluating every
    ``eval_minutes`` (every ``eval_every`` iterations if > 0: the same looks on any machine) and at the end.

    ``resume``: continue the run in ``out`` from its checkpoint (its own config; the minutes count
    the run's training time in all sessions).
    """
    # a full run folder: config, checkpoints, metrics.csv
    runner = resume_run(out, progress=False) if resume else start_run(cfg, out, progress=False)
    evals: list[dict] = []
    env_s, steps_before, seconds_before = 0.0, runner.total_steps, runner.elapsed_s  # this session's throughput
    next_eval = (np.floor(runner.elapsed_s / (eval_minutes * 60.0)) + 1) * eval_minutes * 60.0
    while runner.elapsed_s < minutes * 60.0 and (env_steps <= 0 or runner.total_steps < env_steps):
        stats = runner.step()
        runner.log(stats)
        env_s += stats["time/env_s"]
        if (runner.iteration % eval_every == 0) if eval_every > 0 else runner.elapsed_s >= next_eval:
            next_eval += eval_minutes * 60.0
            e = evaluate(runner, out, trials, seed, humans)
            evals.append(e)
            print(f"{label} {e['train_minutes']:6.2f} min  it {e['iteration']:5d}  success {e['success']:.2f}  "
                  f"swing {e['swing']:.2f}  rise {e['head_rise_median_m']:.3f} m  knock at {e['knock_time_median_s']:.2f} s  "
                  f"frechet {e['frechet_m']:.3f} m "
                  f"(floor {e['frechet_floor_m']:.3f})  arm {e['arm_frechet_rad']:.3f} rad  env steps {e['env_steps']}",
                  flush=True)
            if stop_when is not None and stop_when(e):
                break
    if not evals or evals[-1]["iteration"] != runner.iteration:
        evals.append(evaluate(runner, out, trials, seed, humans))
    runner.save()
    runner.export(out / "policy.pt")
    throughput = {
        "train_steps_per_s": (runner.total_steps - steps_before) / max(runner.elapsed_s - seconds_before, 1e-9),
        "env_only_steps_per_s": (runner.total_steps - steps_before) / max(env_s, 1e-9),
    }
    throughput["ratio"] = throughput["train_steps_per_s"] / throughput["env_only_steps_per_s"]
    return evals, throughput


def add_step_budget(p: argparse.ArgumentParser) -> None:
    """The options that make a run's budget and looks the same on machines of any speed."""
    p.add_argument("--env-steps", type=int, default=0, help="training budget in env steps too (0: minutes only)")
    p.add_argument("--eval-every", type=int, default=0, metavar="K",
                   help="evaluate every K training iterations instead of every --eval-minutes")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="prior")
    p.add_argument("--motions", nargs="+", default=[str(MOTIONS)], help="clips to train on")
    p.add_argument("--reference", nargs="+", help="clips the Frechet distances are measured against (default: --motions; "
                                                  "a clip left out of --motions gives the held-out figure)")
    p.add_argument("--minutes", type=float, default=10.0, help="training budget per run, minutes")
    p.add_argument("--eval-minutes", type=float, default=2.0, help="training minutes between evaluations")
    add_step_budget(p)
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--seed", type=int, default=0, help="seed of the evaluation placements (training: --set seed=N)")
    p.add_argument("--baseline", choices=["rl-noamp", "no-style"], default="rl-noamp",
                   help="rl-noamp: the recipe without the clips (no style, no clone); no-style: style weight 0 only")
    p.add_argument("--baseline-frechet", type=float, help="RL-noAMP mean Frechet (m); skips training the baseline")
    p.add_argument("--baseline-floor", type=float,
                   help="its floor on the same nails (m; default: each look's own, the same starts)")
    p.add_argument("--human-from", type=float, default=ARM_START_HEIGHT, metavar="M",
                   help=f"human head paths from M m up their wind-up (hmamp evaluate --human-from; default {ARM_START_HEIGHT})")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config overrides (both runs)")
    p.add_argument("--baseline-set", action="append", default=[], metavar="KEY=VALUE",
                   help="overrides for the baseline run only (e.g. ppo.init_std=0.3)")
    p.add_argument("--full", action="store_true", help="train the whole budget even once the skill is reached")
    p.add_argument("--resume", action="store_true",
                   help="continue --out's HMAMP run from its checkpoint until --minutes of training in all "
                        "(the run's own config; needs --baseline-frechet, takes no --set)")
    p.add_argument("--out", default="runs/time_to_skill")
    p.add_argument("--json", help="write the figures here")
    args = p.parse_args(argv)
    if not args.human_from >= 0:
        p.error(f"--human-from must be a height >= 0 m, got {args.human_from}")
    if args.resume and (args.baseline_frechet is None or args.set):
        p.error("--resume continues a run with its own config and no baseline run: give --baseline-frechet, no --set")

    out = Path(args.out)
    if args.resume:
        cfg = load_config(out / "hmamp" / CONFIG_FILE)
    else:
        cfg = config_io.override(preset(args.preset), args.set)
        cfg.motion.clips = list(args.motions)
        cfg.num_iterations = 10**9  # the budget is wall time
        cfg.look.every = 0  # the benchmark looks by the clock (--eval-minutes) itself
    validate(cfg)
    reference = args.reference or args.motions
    humans = ev.human_reference(reference, args.human_from)
    report: dict = {"preset": None if args.resume else args.preset, "resumed": args.resume,
                    "overrides": args.set, "baseline": args.baseline,
                    "baseline_overrides": args.baseline_set,
                    "minutes": args.minutes, "env_steps_budget": args.env_steps, "trials": args.trials,
                    "human_from_m": args.human_from,
                    "config": config_io.to_dict(cfg)}

    baseline, baseline_floor = args.baseline_frechet, args.baseline_floor
    if baseline is None:
        b_cfg = rl_noamp(cfg) if args.baseline == "rl-noamp" else dataclasses.replace(cfg, style_weight=0.0)
        b_cfg = validate(config_io.override(b_cfg, args.baseline_set))
        b_evals, b_tp = train_and_evaluate(b_cfg, out / "rl_noamp", args.minutes, args.minutes, args.trials,
                                           args.seed, humans, label="rl-noamp", env_steps=args.env_steps)
        baseline, baseline_floor = b_evals[-1]["frechet_m"], b_evals[-1]["frechet_floor_m"]
        report["rl_noamp"] = {"evaluations": b_evals, "throughput": b_tp}
    report["baseline_frechet_m"], report["baseline_floor_m"] = baseline, baseline_floor

    def reached_skill(e: dict) -> bool:
        return skilled(e, baseline, baseline_floor)

    t0 = time.time()
    evals, tp = train_and_evaluate(cfg, out / "hmamp", args.minutes, args.eval_minutes, args.trials, args.seed,
                                   humans, stop_when=None if args.full else reached_skill, label="hmamp",
                                   resume=args.resume, env_steps=args.env_steps, eval_every=args.eval_every)
    reached = next((e for e in evals if reached_skill(e)), None)
    swinging = next((e for e in evals if knocks_with_swing(e)), None)
    report["hmamp"] = {"evaluations": evals, "throughput": tp, "wall_minutes_with_eval": (time.time() - t0) / 60}
    report["time_to_skill_minutes"] = reached["train_minutes"] if reached else None
    report["time_to_knocks_with_swing_minutes"] = swinging["train_minutes"] if swinging else None
    if reached:
        print(f"skill reached after {reached['train_minutes']:.1f} training minutes ({reached['env_steps']} env steps; "
              f"Frechet {reached['frechet_m']:.3f} m, above the floor {frechet_ratio(reached, baseline, baseline_floor):.2f}x "
              f"RL-noAMP's, raw {reached['frechet_m'] / baseline:.2f}x)")
    else:
        print(f"skill not reached within {args.minutes:g} training minutes")
    if swinging:
        print(f"knocks >= {SKILL_KNOCKS:.0%} with a swing in as many after {swinging['train_minutes']:.1f} training minutes "
              f"(Frechet {swinging['frechet_m']:.3f} m)")
    print(f"throughput: {tp['train_steps_per_s']:.0f} env steps/s training, {tp['env_only_steps_per_s']:.0f} env-only "
          f"(ratio {tp['ratio']:.2f}, goal >= 0.5); RL-noAMP Frechet {baseline:.3f} m")
    if args.json:
        write_json(args.json, report)
    else:
        json.dump({k: report[k] for k in ("time_to_skill_minutes", "time_to_knocks_with_swing_minutes",
                                          "baseline_frechet_m")}, sys.stdout)
        print()
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except UserError as err:  # a bad option or an existing --out: one line, as the CLI
        print(f"hmamp: error: {err.line()}", file=sys.stderr)
        sys.exit(2)
