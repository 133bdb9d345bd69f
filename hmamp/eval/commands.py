"""``hmamp evaluate``, ``hmamp report``, ``hmamp demo``."""

from __future__ import annotations

import argparse
from pathlib import Path

from hmamp.cli_args import check_output_file, finite_float, positive_int
from hmamp.eval.methods import METHODS
from hmamp.motion.clip import ARM_START_HEIGHT
from hmamp.sim.env_config import ARMS
from hmamp.tasks import TASKS


def cmd_evaluate(args: argparse.Namespace) -> int:
    from hmamp.eval import evaluate as ev
    from hmamp.fileio import write_json, write_text

    check_output_file(args.json, "--json")
    check_output_file(args.csv, "--csv")
    env_cfg = ev.eval_env_config(min(args.envs, args.trials), args.clean, args.backend)
    controller, source, env_cfg = ev.setup_controller(args.method, env_cfg, args.run, args.policy, args.arm, args.task)
    humans, angles = ev.human_reference(args.reference, args.human_from)
    placements = ev.nail_placements(env_cfg, args.trials, args.seed)
    trials = ev.run_trials(controller, env_cfg, placements, args.seed, humans, desc=f"evaluate {args.method}",
                           human_angles=angles)
    result = ev.result_dict(args.method, source, args.seed, env_cfg, trials, humans)
    randomized = "off" if args.clean else "on (as in training)"
    print(f"{args.method}: {args.trials} trials, seed {args.seed}, source {source}; randomization and observation noise {randomized}")
    print(ev.format_table({args.method: result["summary"]}))
    if args.json:
        write_json(args.json, result)
    if args.csv:
        write_text(args.csv, ev.csv_text(trials, env_cfg))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from hmamp.eval.report import write_report

    write_report(args.runs, args.out, args.eval or [], videos=not args.no_video)
    print(f"report written to {Path(args.out) / 'index.md'} and index.html")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from hmamp.eval.demo import run_demo

    return run_demo(args)


def add_evaluate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trials", type=positive_int("--trials"), default=100, help="number of nail placements (default 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the placements and the randomization (default 0)")
    p.add_argument("--envs", type=positive_int("--envs"), default=50, help="parallel environments per batch (default 50)")
    p.add_argument("--clean", action="store_true", help="turn domain randomization and observation noise off")
    p.add_argument("--backend", choices=("cpu", "warp"), default="cpu",
                   help="physics: cpu (MuJoCo, the default) or warp (MuJoCo Warp, a GPU where there is one)")
    p.add_argument("--reference", "--motions", dest="reference", nargs="+", metavar="PATH",
                   help="human clips the Frechet distances are measured against (default: built-in); "
                        "give clips not used in training for a held-out figure")
    p.add_argument("--human-from", type=finite_float("--human-from", minimum=0.0), default=ARM_START_HEIGHT, metavar="M",
                   help="compare with the human head paths from where the wind-up first reaches M metres above the "
                        f"strike point (default {ARM_START_HEIGHT}: where the arm starts; 0: the whole clips, "
                        "which start on the nail)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="run a method on random nail placements; mean +- 95%% CI of every metric",
        description="Evaluate a method on N random nail placements (the same for every method given the seed). "
        "Randomization and observation noise are on as in training unless --clean.",
    )
    p.add_argument("--method", required=True, choices=METHODS,
                   help="hmamp: the motion prior alone; clone: the clone accelerator (beyond the paper)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--run", metavar="DIR", help="training run folder (its policy.pt or newest checkpoint)")
    src.add_argument("--policy", metavar="FILE", help="a policy.pt file")
    add_evaluate_args(p)
    p.add_argument("--arm", choices=ARMS,
                   help="gen3: the Kinova Gen3 under its limits; unlimited: the authors' simulated arm, no speed "
                        "limits (env.arm; default: the arm the policy was trained on, gen3 for dppcp)")
    p.add_argument("--task", choices=tuple(TASKS),
                   help="the task (env.task; default: the task the policy was trained at, hammer for dppcp)")
    p.add_argument("--json", metavar="PATH", help="write summary, per-trial metrics and traces as JSON")
    p.add_argument("--csv", metavar="PATH", help="write per-trial metrics as CSV")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("report", help="write the comparison report (markdown, HTML, figures, videos)")
    p.add_argument("runs", nargs="*", metavar="RUN_DIR", help="training run folders (their metrics.csv feeds the curves)")
    p.add_argument("--out", default="report", help="output folder (default report/)")
    p.add_argument("--eval", nargs="+", metavar="JSON", help="evaluation files written by hmamp evaluate --json")
    p.add_argument("--no-video", action="store_true", help="skip the MP4s")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("demo", help="evaluate the shipped policies against the baselines and write the report")
    p.add_argument("--out", default="report", help="report folder (default report/)")
    p.add_argument("--train", action="store_true", help="retrain the three learned policies first (prior, clone, rl-noamp)")
    p.add_argument("--runs-dir", default="runs/demo", help="where --train writes its runs (default runs/demo)")
    p.add_argument("--iterations", type=positive_int("--iterations"), help="training iterations for --train")
    add_evaluate_args(p)
    p.set_defaults(func=cmd_demo, trials=100)
