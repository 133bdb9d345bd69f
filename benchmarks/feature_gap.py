"""Which discriminator features the arm can match (not a test): the clips' ``amp_features``
beside the arm's, column by column.

    python benchmarks/feature_gap.py --motions ../shared/datasets/hammer_motions [--policy P.pt]

For each of the 17 feature columns it prints the reference clips' mean, spread and range (the
clips at the control rate, played ``--time-scale`` times slower), the same for the arm at the
reference starts (``hmamp.tasks.hammer.start_poses``: head and hammer pitch posed as the clip's) and, with
``--policy``, over that policy's rollouts from the home pose; and how well that one column alone
tells the clips from the arm (``sep``: the rank AUC folded to [0.5, 1]; 0.5 = indistinguishable).
A column on which every pose the arm reaches stays apart from the clips is one the discriminator
can always use, whatever the policy does: its style reward saturates.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from hmamp.motion.clip import reference_clips
from hmamp.motion.dataset import clip_features
from hmamp.motion.features import amp_features
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks.hammer.env import HammerEnv

COLUMNS = ("upper_x", "upper_y", "upper_z", "fore_x", "fore_y", "fore_z", "tool_x", "tool_y", "tool_z",
           "elbow", "wrist", "face_x", "face_y", "face_z", "head_x", "head_y", "head_z")


def separation(a: np.ndarray, b: np.ndarray) -> float:
    """Rank AUC of ``a`` against ``b`` (1-D samples), folded: 0.5 overlap, 1 apart."""
    ranks = np.empty(len(a) + len(b))
    ranks[np.argsort(np.concatenate([a, b]), kind="stable")] = np.arange(len(ranks))
    auc = (ranks[: len(a)].mean() - (len(a) - 1) / 2) / len(b)
    return float(max(auc, 1.0 - auc))


def start_pose_features(clips, time_scale: float, n: int, seed: int) -> np.ndarray:
    env = HammerEnv(EnvConfig(num_envs=n, threads=1, start_pose_fraction=1.0), seed=seed)
    env.use_reference_starts(clips, time_scale)
    env.reset(seed=seed)
    return amp_features(env.keypoints(), env.targets())


def policy_features(path: str, n: int, seed: int) -> np.ndarray:
    from hmamp.eval.evaluate import eval_env_config, setup_controller

    controller, _, cfg = setup_controller("hmamp", eval_env_config(n, clean=False), policy=path)
    env = HammerEnv(dataclasses.replace(cfg, threads=1), seed=seed)
    obs = env.reset(seed=seed)
    controller.reset(env)
    frames, alive = [], np.ones(n, bool)
    for _ in range(cfg.episode_steps):
        obs, _, terminated, truncated, info = env.step(controller.act(obs, env))
        frames.append(amp_features(info["keypoints"], info["target"])[alive])
        alive &= ~(np.asarray(terminated) | np.asarray(truncated))
        if not alive.any():
            break
    return np.concatenate(frames)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--motions", nargs="+", default=[], help="clip files or folders (default: the built-in clip)")
    p.add_argument("--time-scale", type=float, default=5.0, help="the clips played this many times slower")
    p.add_argument("--policy", help="also a policy's rollouts from the home pose")
    p.add_argument("--envs", type=int, default=256)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    clips = reference_clips(args.motions)
    ref = np.concatenate([clip_features(c, EnvConfig().control_dt / args.time_scale) for c in clips])
    arms = {"starts": start_pose_features(clips, args.time_scale, args.envs, args.seed)}
    if args.policy:
        arms["policy"] = policy_features(args.policy, min(args.envs, 64), args.seed)
    print(f"{'column':8s} {'clips mean±std [min, max]':>28s}" + "".join(f" | {k + ' mean±std':>16s}   sep" for k in arms))
    for i, name in enumerate(COLUMNS):
        r = ref[:, i]
        line = f"{name:8s} {r.mean():7.2f}±{r.std():4.2f} [{r.min():5.2f}, {r.max():5.2f}]   "
        for a in arms.values():
            line += f" | {a[:, i].mean():10.2f}±{a[:, i].std():4.2f} {separation(r, a[:, i]):5.2f}"
        print(line)


if __name__ == "__main__":
    main()
