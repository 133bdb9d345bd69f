"""How a run's discriminator scores policies (not a test): the mean style reward of their rollouts.

    python benchmarks/style_scores.py RUN [POLICY.pt ...] [--episodes 32] [--scripted-rises 0 15 25]

Loads the discriminator of ``RUN/checkpoint.pt`` and plays each policy from the home pose (no
reference starts) on ``--episodes`` random nails, scoring every step's window as training does.
Prints the mean style reward over reference windows, and per policy: knock rate, median knock
step, mean style reward over the steps played, and the median head rise (m) above its start.
Tells whether the style prior prefers one behaviour (a wind-up) to another (a straight push).
``--scripted-rises N ...`` (runs with ``env.action_mode=cartesian``) also scores scripted strikes:
the head rises (0.5 m/s up, 0.2 m/s back) for N control steps, then heads for the nail at
1.5 m/s (the twist the env scales into the speed limits): N = 0 is a straight strike.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from hmamp.learn.policy import load_policy
from hmamp.learn.runner import CHECKPOINT_FILE, AMPRunner
from hmamp.learn.style import advance_windows, fresh_windows
from hmamp.learn.train import CONFIG_FILE, load_config, make_runner
from hmamp.tasks.hammer.env import HammerEnv


def scripted_strike(rise_steps: int):
    """A cartesian actor ``(obs, env, t) -> (N, 6)``: rise for ``rise_steps``, then strike."""
    def act(obs: np.ndarray, env: HammerEnv, t: int) -> np.ndarray:
        a = np.zeros((env.num_envs, 6))
        if t < rise_steps:
            a[:, 0], a[:, 2] = -0.2, 0.5
        else:
            to_nail = env.targets() - env.keypoints()[:, 6]
            a[:, :3] = 1.5 * to_nail / np.linalg.norm(to_nail, axis=1, keepdims=True)
        return a
    return act


def score(runner: AMPRunner, act, episodes: int, seed: int) -> dict[str, float]:
    """Play ``act(obs, env, t)`` from home on ``episodes`` random nails; its knocks and style."""
    cfg, style = runner.cfg, runner.style
    env = HammerEnv(dataclasses.replace(cfg.env, num_envs=episodes, start_pose_fraction=0.0), seed=seed)
    obs = env.reset(seed=seed)
    frame = style.features(env.keypoints(), env.targets())
    window = fresh_windows(frame, cfg.motion.history)
    alive = np.ones(episodes, bool)
    knock_step = np.full(episodes, -1)
    head0 = env.keypoints()[:, 6, 2].copy()
    peak = head0.copy()
    styles = []
    for t in range(cfg.env.episode_steps):
        obs, _, terminated, truncated, info = env.step(act(obs, env, t))
        window = advance_windows(window, style.features(info["keypoints"], info["target"]))
        r_s, _ = style.amp.style_reward(window)
        styles.append(np.where(alive, r_s.cpu().numpy(), np.nan))
        peak = np.where(alive, np.maximum(peak, info["signals"]["head_pos"][:, 2]), peak)
        knock_step[info["success"] & alive] = t
        alive &= ~(terminated | truncated)
        if not alive.any():
            break
    knocked = knock_step >= 0
    return {
        "knocks": float(knocked.mean()),
        "median_knock_step": float(np.median(knock_step[knocked])) if knocked.any() else float("nan"),
        "mean_style": float(np.nanmean(np.array(styles))),
        "median_head_rise_m": float(np.median(peak - head0)),
    }


def policy_actor(path: Path, runner: AMPRunner):
    policy = load_policy(path, obs_layout=runner.obs_layout)
    return lambda obs, env, t: policy.act(obs)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a run folder with config.yaml and checkpoint.pt")
    p.add_argument("policies", type=Path, nargs="*")
    p.add_argument("--scripted-rises", type=int, nargs="*", default=[], metavar="N",
                   help="also score scripted cartesian strikes after N steps of rise")
    p.add_argument("--episodes", type=int, default=32)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)

    cfg = load_config(args.run / CONFIG_FILE)
    cfg.env.start_pose_fraction = 0.0
    if args.scripted_rises and cfg.env.action_mode != "cartesian":
        print("hmamp: error: --scripted-rises needs a run with env.action_mode=cartesian", file=sys.stderr)
        return 2
    runner = make_runner(cfg, progress=False)
    if runner.style is None:
        print("hmamp: error: this run has no discriminator (style_weight 0)", file=sys.stderr)
        return 2
    runner.load(args.run / CHECKPOINT_FILE)
    r_ref, _ = runner.style.amp.style_reward(runner.style.sample_reference(4096))
    print(f"reference windows: mean style {float(r_ref.mean()):.3f}")
    actors = {str(path): policy_actor(path, runner) for path in args.policies}
    actors.update({f"scripted strike after {n} steps of rise": scripted_strike(n) for n in args.scripted_rises})
    for name, act in actors.items():
        s = score(runner, act, args.episodes, args.seed)
        print(f"{name}: knocks {s['knocks']:.2f}  median knock step {s['median_knock_step']:.1f}  "
              f"mean style {s['mean_style']:.3f}  median head rise {s['median_head_rise_m']:.3f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
