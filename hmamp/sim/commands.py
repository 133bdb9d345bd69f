"""``hmamp sim render`` and ``hmamp bench sim``."""

from __future__ import annotations

import argparse
import json
from hmamp.errors import UserError
from hmamp.tasks import TASKS


def _positive(kind):
    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if v <= 0:
            raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
        return v

    return parse


def cmd_render(args: argparse.Namespace) -> int:
    import numpy as np

    from hmamp.progress import bar
    from hmamp.sim.env_config import EnvConfig
    from hmamp.sim.render import render_episode
    from hmamp.tasks import make_env
    from hmamp.tasks.hammer.scripted import scripted_strike_actions

    if not str(args.out).endswith(".mp4"):
        raise UserError("output must be an .mp4 file", f"--out {args.out}")
    env = make_env(EnvConfig(task=args.task, num_envs=1, threads=1, randomize=False, obs_noise=False), seed=args.seed)
    env.reset(seed=args.seed)
    rng = np.random.default_rng(args.seed)
    if args.policy == "scripted":
        actions = scripted_strike_actions(env)[:, 0]
    else:
        actions = rng.uniform(-1, 1, (args.steps, 7)).astype(np.float32)
    actions = actions[: args.steps]
    qpos = [env.backend.qpos[0].copy()]
    with bar(len(actions), "simulate", unit="step") as pb:
        for a in actions:
            _, _, term, trunc, info = env.step(a[None])
            qpos.append(env.backend.qpos[0].copy() if not (term[0] or trunc[0]) else qpos[-1])
            pb.update(1)
            if term[0] or trunc[0]:
                print(f"episode ended at step {len(qpos) - 1}: success={bool(info['success'][0])} failure={bool(info['failure'][0])}")
                break
    path = render_episode(env, np.array(qpos), args.out)  # the task's objects where this episode put them
    print(f"wrote {path} ({len(qpos)} frames)")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from hmamp.fileio import write_json
    from hmamp.tasks.hammer.bench import bench_sim

    res = bench_sim(args.envs, args.seconds, args.threads, backend=args.backend, action_mode=args.action_mode)
    print(json.dumps(res, indent=2))
    if args.json:
        write_json(args.json, res)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    sim = sub.add_parser("sim", help="the simulated world: render episodes")
    ssub = sim.add_subparsers(dest="command", metavar="<command>", required=True)
    p = ssub.add_parser("render", help="render a scripted or random episode to MP4 (offscreen)")
    p.add_argument("--out", required=True, help="output .mp4 path")
    p.add_argument("--steps", type=_positive(int), default=152, help="at most this many control steps (default 152)")
    p.add_argument("--policy", choices=("scripted", "random"), default="scripted")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--task", choices=tuple(TASKS), default="hammer", help="the task (default hammer)")
    p.set_defaults(func=cmd_render)

    bench = sub.add_parser("bench", help="benchmarks")
    bsub = bench.add_subparsers(dest="command", metavar="<command>", required=True)
    b = bsub.add_parser("sim", help="HammerEnv control steps/s vs raw mujoco.rollout")
    b.add_argument("--envs", type=_positive(int), default=256, help="environments (default 256, the prior preset's)")
    b.add_argument("--action-mode", choices=("absolute", "cartesian"), default="cartesian",
                   help="the env's action mapping (default cartesian, the presets')")
    b.add_argument("--seconds", type=_positive(float), default=20.0, help="total measuring time (warp: half on each backend)")
    b.add_argument("--threads", type=int, default=0, help="0: one per CPU core")
    b.add_argument("--backend", choices=("cpu", "warp"), default="cpu",
                   help="cpu: the env beside raw mujoco.rollout; warp: the env on MuJoCo Warp beside the CPU backend")
    b.add_argument("--json", help="write the figures to this JSON file")
    b.set_defaults(func=cmd_bench)
