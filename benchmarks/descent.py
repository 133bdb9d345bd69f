"""Why a wound-up policy does not come down (not a test): what it asks, what the arm can give.

    python benchmarks/descent.py RUN POLICY.pt [--nails 20] [--seed 17]

Plays ``POLICY.pt`` (a cartesian-action policy, e.g. a look's ``policy_itNNNNNN.pt``) with the
run's env settings from the home pose on ``--nails`` nails and prints, per phase of the episode
(control steps), the medians over envs and steps of: the head's height above the nail (m), the
head speed the policy asks for (m/s) and the turn rate (rad/s), the share of that command the
joint speed limits let through (``hmamp.sim.reference.scaled_into_limits`` scales the joint
velocities as a whole), the same share without the null-space drift home and for the
translation alone, the fastest straight-down head speed the arm's joints allow at that
pose (m/s), the downward head speed the scaled command carries and the head's actual
downward speed (m/s). A policy that asks for metres per second where the pose allows less than half a
metre per second cannot reach the nail before its episode ends.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from hmamp.learn.policy import load_policy
from hmamp.learn.train import CONFIG_FILE, load_config
from hmamp.motion.features import HEAD
from hmamp.sim.task_space import joint_velocities
from hmamp.tasks.hammer.env import HammerEnv

PHASES = ((0, 40), (40, 75), (75, 110), (110, 152))  # control steps; the prior preset's beat is at 75
DOWN_PROBE = 100.0  # m/s asked straight down, far above any limit: what passes is the pose's best


def passed(env: HammerEnv, jac: np.ndarray, twist: np.ndarray, null_gain: float) -> np.ndarray:
    """(N,) the share of ``twist (N, 6)`` the speed limits let through at the reference pose,
    whose head Jacobians are ``jac (N, 6, 7)``."""
    qd = joint_velocities(jac, twist, env._q_ref, env._home, null_gain)
    return 1.0 / np.maximum((np.abs(qd) / env._vmax).max(axis=1), 1.0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path)
    p.add_argument("policy", type=Path)
    p.add_argument("--nails", type=int, default=20)
    p.add_argument("--seed", type=int, default=17, help="placement seed of the nails")
    args = p.parse_args(argv)
    cfg = load_config(args.run / CONFIG_FILE)
    if cfg.env.action_mode != "cartesian":
        p.error("the run's env.action_mode is not cartesian")
    env = HammerEnv(dataclasses.replace(cfg.env, num_envs=args.nails, threads=1), seed=args.seed)
    policy = load_policy(args.policy)
    obs = env.reset(seed=args.seed)
    e = cfg.env
    down = np.zeros((args.nails, 6))
    down[:, 2] = -DOWN_PROBE
    rows = []
    for _ in range(e.episode_steps):
        a = np.clip(policy.act(obs), -e.action_clip, e.action_clip).astype(np.float64)
        twist = np.concatenate([e.head_speed * a[:, :3], e.turn_rate * a[:, 3:]], axis=1)
        translation = np.concatenate([twist[:, :3], np.zeros((args.nails, 3))], axis=1)
        jac = env._head_jacobian(env._q_ref)
        rows.append(np.stack([np.linalg.norm(twist[:, :3], axis=1), np.linalg.norm(twist[:, 3:], axis=1),
                              passed(env, jac, twist, e.null_gain), passed(env, jac, twist, 0.0),
                              passed(env, jac, translation, e.null_gain), DOWN_PROBE * passed(env, jac, down, 0.0)],
                             axis=1))
        passed_down = -twist[:, 2] * rows[-1][:, 2]  # m/s downward that the scaled command carries
        obs, _, _, _, info = env.step(a)
        height = info["keypoints"][:, HEAD, 2] - info["target"][:, 2]
        rows[-1] = np.column_stack([rows[-1], height, passed_down])
    r = np.array(rows)  # (steps, envs, 8)
    fall = -np.diff(r[:, :, 6], axis=0, prepend=r[:1, :, 6]) / e.control_dt  # m/s the head came down
    print(f"{args.policy}: {args.nails} nails of seed {args.seed} from the home pose")
    print(f"{'steps':>9} {'height m':>9} {'asks m/s':>9} {'rad/s':>6} {'passed':>7} {'no drift':>9} "
          f"{'transl.':>8} {'down max m/s':>13} {'down asked':>11} {'came down':>10}")
    for lo, hi in PHASES:
        m = np.median(r[lo:hi].reshape(-1, r.shape[-1]), axis=0)
        f = np.median(fall[lo:hi])
        print(f"{lo:>4}-{hi:<4} {m[6]:>9.3f} {m[0]:>9.2f} {m[1]:>6.2f} {m[2]:>7.3f} {m[3]:>9.3f} {m[4]:>8.3f} "
              f"{m[5]:>13.2f} {m[7]:>11.2f} {f:>10.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
