"""``hmamp train``: AMP + PPO training from a preset, with overrides, resumable.

It sits above ``hmamp.learn`` and ``hmamp.eval``: it wires the looks (an evaluation) into the
learner's loop, so that the learner never imports the evaluation."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from hmamp import config as config_io
from hmamp.errors import UserError
from hmamp.tasks import TASKS

EPILOG = """examples:
  hmamp train --preset quick --out runs/smoke
  hmamp train --motions ../shared/datasets/hammer_motions --out runs/hmamp
  hmamp train --method rl-noamp --out runs/rl_noamp      # the RL-noAMP baseline: no human motion
  hmamp train --style-weight 0 --out runs/no_style        # the control: no style reward, all else kept
  hmamp train --preset clone --out runs/clone              # the clone accelerator (beyond the paper)
  hmamp train --task wall-nail --out runs/wall             # a nail in a vertical board (docs/NEW_TASK.md)
  hmamp train --out runs/hmamp --resume                  # continue after a crash or kill
  hmamp train --motions DIR --look-every 25 --out runs/h   # look twice as often for policy_best.pt
  hmamp train --set amp.grad_penalty=10 --set ppo.num_mini_batches=2 --out runs/x
  torchrun --nproc_per_node 2 -m hmamp train --out runs/ddp   # 2 processes, gradients averaged
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train a policy with AMP + PPO", epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Train a hammering policy: task reward + human-style reward (AMP), PPO.")
    p.add_argument("--preset", default=None, choices=["quick", "clone", "prior", "prior-unlimited", "paper"],
                   help="starting configuration (default: prior, the clips only through the style reward, "
                        "as in the paper; prior-unlimited: the same on the authors' arm without speed limits; "
                        "clone: the clone accelerator, beyond the paper)")
    p.add_argument("--method", choices=["hmamp", "rl-noamp"],
                   help="hmamp (default), or the RL-noAMP baseline: the preset without any use of the clips "
                        "(no style reward, no clone, no reference starts; hmamp.learn.config.rl_noamp)")
    p.add_argument("--task", choices=tuple(TASKS), help="the task (env.task; default hammer: the nail in a block on the table)")
    p.add_argument("--motions", nargs="+", metavar="PATH", help="reference clip files or folders (default: built-in clip)")
    p.add_argument("--style-weight", type=float, metavar="B",
                   help="beta_s of r = alpha_g r_g + beta_s r_s; 0 removes the style reward only")
    p.add_argument("--num-envs", type=int, metavar="N", help="parallel environments")
    p.add_argument("--iterations", type=int, metavar="K", help="training iterations (with --resume: the new total)")
    p.add_argument("--seed", type=int, metavar="S", help="random seed")
    p.add_argument("--look-every", type=int, metavar="K",
                   help="every K iterations play the policy on look.trials nails and keep the best as "
                        "policy_best.pt (min of knock and backswing rates, then their sum, then head-path Frechet; 0: off)")
    p.add_argument("--init-from", metavar="CKPT", help="start the actor and critic from this training checkpoint "
                                                       "(e.g. a task-only run's, before the style reward is added)")
    p.add_argument("--out", default="runs/train", metavar="DIR", help="run folder (default: runs/train)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any config field, e.g. amp.learning_rate=5e-5 (repeatable)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hmamp.learn import distributed

    try:
        return train(args)
    finally:
        distributed.close()


def train(args: argparse.Namespace) -> int:
    """``hmamp train``; under torchrun every process runs it, rank 0 writes and prints."""
    from hmamp.learn.config import rl_noamp
    from hmamp.learn.presets import preset
    from hmamp.learn.train import resume_run, start_run

    if args.resume:
        changed = [flag for flag, value in (("--preset", args.preset), ("--task", args.task), ("--motions", args.motions),
                                            ("--method", args.method),
                                            ("--style-weight", args.style_weight), ("--num-envs", args.num_envs),
                                            ("--init-from", args.init_from),
                                            ("--seed", args.seed), ("--look-every", args.look_every),
                                            ("--set", args.set or None)) if value is not None]
        if changed:
            raise UserError(f"{changed[0]} cannot change a run being resumed (only --iterations can)", "--resume")
        if not (Path(args.out) / "config.yaml").exists():
            raise UserError("no run to resume here (config.yaml missing)", args.out)
        from hmamp.eval.looks import LOOKS_FILE, read_looks

        read_looks(Path(args.out) / LOOKS_FILE)  # refused before anything in the folder changes
        runner = resume_run(args.out, args.iterations, progress=not args.no_progress)
    else:
        cfg = preset(args.preset or "prior")
        if args.method == "rl-noamp":
            if args.style_weight:
                raise UserError("RL-noAMP has no style reward; leave --style-weight out", "--style-weight")
            cfg = rl_noamp(cfg)
        cfg = config_io.override(cfg, args.set)
        if args.task is not None:
            cfg.env = dataclasses.replace(cfg.env, task=args.task)
        if args.motions is not None:
            cfg.motion.clips = [str(m) for m in args.motions]
        if args.style_weight is not None:
            cfg.style_weight = args.style_weight
        if args.num_envs is not None:
            cfg.env = dataclasses.replace(cfg.env, num_envs=args.num_envs)
        if args.iterations is not None:
            cfg.num_iterations = args.iterations
        if args.seed is not None:
            cfg.seed = args.seed
        if args.look_every is not None:
            cfg.look.every = args.look_every
        if args.init_from is not None:
            cfg.init_from = str(args.init_from)
        runner = start_run(cfg, args.out, progress=not args.no_progress)
    from hmamp.eval import looks

    last = looks.train_with_looks(runner, args.out)
    success = last.get("episode/success")
    if runner.ranks.is_main:
        print(f"trained {runner.iteration} iterations, {runner.total_steps} env steps in {runner.elapsed_s:.0f} s"
              + (f", success {success:.2f}" if success is not None else "") + f"; policy: {Path(args.out) / 'policy.pt'}")
    return 0
