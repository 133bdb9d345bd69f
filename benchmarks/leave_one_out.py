"""Every seed, clips left out in turn (not a test): the share of seeds that reach the skill, and when.

    python benchmarks/leave_one_out.py --seeds 41..50 --minutes 15 --controls 3 --out runs/loo

Seed ``k``-th of ``--seeds`` trains on all clips but the ``k mod 5``-th and is measured against
that one (``benchmarks/time_to_skill.py``: a look every ``--eval-minutes`` of training on
``--trials`` fresh nails of placement ``--seed``, from the home pose). The RL-noAMP baseline
(the recipe without the clips, the same budget) is trained once, first, alone — it never sees a
clip, so one policy serves every held-out clip — and its head-path Frechet distance to each clip
is measured on the same nails. ``--parallel`` runs go side by side (one MuJoCo and one torch
thread each). The first ``--controls`` seeds run again with the style weight at 0 (the control
of the wind-up: a swing counts as the prior's only if its control does not swing).

Prints one row per seed (minutes and env steps to the skill, the last look) and the summary: the
share of seeds that reached the skill, the median minutes and env steps among them, the
controls' highest wind-up rate at any look. Resumable: a seed whose JSON exists is not rerun.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import time_to_skill as tts  # noqa: E402  (the benchmark beside this one)

from hmamp import config as config_io  # noqa: E402
from hmamp.eval import evaluate as ev  # noqa: E402
from hmamp.eval.looks import look_at_policy  # noqa: E402
from hmamp.fileio import write_json  # noqa: E402
from hmamp.learn.config import rl_noamp, validate  # noqa: E402
from hmamp.learn.presets import preset  # noqa: E402
from hmamp.motion.clip import ARM_START_HEIGHT, clip_paths  # noqa: E402


def seed_list(text: list[str]) -> list[int]:
    """``["1..3", "7"]`` -> ``[1, 2, 3, 7]``."""
    out: list[int] = []
    for t in text:
        lo, _, hi = t.partition("..")
        out += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
    return out


def baseline(args, clips: list[Path], out: Path) -> dict[str, float]:
    """RL-noAMP trained once for the budget, with the threads of one of the seeds' runs; its
    head-path Frechet to each clip on the benchmark's nails."""
    path = out / "rl_noamp.json"
    if args.baseline_frechet:
        given = dict(kv.split("=", 1) for kv in args.baseline_frechet)
        if set(given) != {c.name for c in clips}:
            raise SystemExit(f"--baseline-frechet needs one CLIP=M for each of {', '.join(c.name for c in clips)}")
        write_json(path, {k: float(v) for k, v in given.items()})
    if path.exists():
        return json.loads(path.read_text())
    cfg = config_io.override(rl_noamp(preset(args.preset)), [*args.set, *ONE_CORE])
    cfg.num_iterations, cfg.look.every = 10**9, 0
    validate(cfg)
    humans = ev.human_reference([str(c) for c in clips], args.human_from)
    tts.train_and_evaluate(cfg, out / "rl_noamp", args.minutes, args.minutes, args.trials, args.seed, humans,
                           label="rl-noamp", env_steps=args.env_steps)
    frechet = {}
    for c in clips:
        e = look_at_policy(out / "rl_noamp" / "policy.pt", cfg.env, args.trials, args.seed,
                           ev.human_reference([str(c)], args.human_from))
        frechet[c.name] = e["frechet_m"]
        print(f"rl-noamp against {c.name}: Frechet {e['frechet_m']:.3f} m (floor {e['frechet_floor_m']:.3f})", flush=True)
    write_json(path, frechet)
    return frechet


ONE_CORE = ["env.threads=1", "torch_threads=1"]  # a run of --parallel side by side


def command(args, seed: int, held_out: Path, clips: list[Path], b: float, out: Path, control: bool) -> list[str]:
    sets = [*args.set, *ONE_CORE, f"seed={seed}"] + (["style_weight=0"] if control else [])
    return [sys.executable, str(HERE / "time_to_skill.py"), "--preset", args.preset,
            "--motions", *[str(c) for c in clips if c != held_out], "--reference", str(held_out),
            "--baseline-frechet", f"{b:.6f}", "--minutes", str(args.minutes), "--eval-minutes", str(args.eval_minutes),
            "--env-steps", str(args.env_steps), "--eval-every", str(args.eval_every),
            "--trials", str(args.trials), "--seed", str(args.seed), "--human-from", str(args.human_from),
            "--out", str(out), "--json", str(out) + ".json", *[a for s in sets for a in ("--set", s)]]


def run_all(jobs: list[tuple[str, list[str]]], parallel: int) -> None:
    """Run ``(log path, command)`` jobs, ``parallel`` at a time."""
    waiting, running = list(jobs), []
    while waiting or running:
        while waiting and len(running) < parallel:
            log, cmd = waiting.pop(0)
            print(f"start {Path(log).stem}", flush=True)
            running.append((log, subprocess.Popen(cmd, stdout=open(log, "w"), stderr=subprocess.STDOUT)))
        for job in list(running):
            if job[1].poll() is not None:
                running.remove(job)
                print(f"done  {Path(job[0]).stem} (exit {job[1].returncode})", flush=True)
        time.sleep(1.0)


def summary_row(doc: dict) -> dict:
    evals, b = doc["hmamp"]["evaluations"], doc["baseline_frechet_m"]
    reached = next((e for e in evals if tts.skilled(e, b, doc["baseline_floor_m"])), None)
    last = evals[-1]
    return {"minutes": reached["train_minutes"] if reached else None, "env_steps": reached["env_steps"] if reached else None,
            "last": last, "max_swing": max(e["swing"] for e in evals)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", nargs="+", required=True, help="seeds, e.g. 41..50 (never ones you tuned on)")
    p.add_argument("--clips", default=str(tts.MOTIONS), help="folder of the clips to leave out in turn")
    p.add_argument("--preset", default="prior")
    p.add_argument("--minutes", type=float, default=15.0, help="training budget per run (and RL-noAMP's)")
    p.add_argument("--eval-minutes", type=float, default=1.0)
    tts.add_step_budget(p)
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--seed", type=int, default=7, help="placement seed of the looks' nails")
    p.add_argument("--human-from", type=float, default=ARM_START_HEIGHT)
    p.add_argument("--controls", type=int, default=3, help="the first N seeds again with style weight 0")
    p.add_argument("--parallel", type=int, default=2, help="runs side by side")
    p.add_argument("--baseline-frechet", nargs="+", metavar="CLIP=M",
                   help="RL-noAMP's Frechet (m) to each clip, measured before on the same nails: skips its training")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config overrides (every run)")
    p.add_argument("--out", default="runs/leave_one_out")
    args = p.parse_args(argv)
    seeds = seed_list(args.seeds)
    clips = clip_paths([args.clips])
    if len(clips) < 2:
        p.error(f"--clips needs two clips or more to leave one out, found {len(clips)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    frechet = baseline(args, clips, out)

    runs = [(s, clips[k % len(clips)], False) for k, s in enumerate(seeds)]
    for k, s in enumerate(seeds[:args.controls]):  # the controls early: one after every two seeds
        runs.insert(min(3 * k + 2, len(runs)), (s, clips[k % len(clips)], True))
    names = {(s, c): f"{'control' if c else 'hmamp'}_s{s}" for s, _, c in runs}
    jobs = [(str(out / f"{names[s, c]}.log"), command(args, s, h, clips, frechet[h.name], out / names[s, c], c))
            for s, h, c in runs if not (out / f"{names[s, c]}.json").exists()]
    run_all(jobs, args.parallel)

    rows = {}
    for s, h, c in runs:
        path = out / f"{names[s, c]}.json"
        rows[s, c] = summary_row(json.loads(path.read_text())) if path.exists() else None
    print(f"\n{'seed':>5} {'held out':>12} {'minutes':>8} {'env steps':>10}  last look: knocks / wind-up")
    for s, h, c in runs:
        if c or rows[s, c] is None:
            continue
        r = rows[s, c]
        m = f"{r['minutes']:.1f}" if r["minutes"] is not None else "-"
        st = f"{r['env_steps'] / 1e6:.2f} M" if r["env_steps"] is not None else "-"
        print(f"{s:>5} {h.stem[:12]:>12} {m:>8} {st:>10}  {r['last']['success']:.0%} / {r['last']['swing']:.0%}")
    got = [rows[s, False] for s in seeds if rows[s, False] is not None and rows[s, False]["minutes"] is not None]
    done = [s for s in seeds if rows[s, False] is not None]
    summary = {"seeds": len(done), "reached": len(got),
               "median_minutes": float(np.median([r["minutes"] for r in got])) if got else None,
               "median_env_steps": float(np.median([r["env_steps"] for r in got])) if got else None,
               "control_max_swing": max((rows[s, True]["max_swing"] for s in seeds[:args.controls]
                                         if rows[s, True] is not None), default=None),
               "cpu_count": os.cpu_count(), "parallel": args.parallel, "minutes_budget": args.minutes,
               "env_steps_budget": args.env_steps}
    print(f"skill on {len(got)} of {len(done)} seeds; median {summary['median_minutes']} training minutes, "
          f"{summary['median_env_steps']} env steps; style-0 control: highest wind-up at any look "
          f"{summary['control_max_swing']}")
    write_json(out / "summary.json", summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
