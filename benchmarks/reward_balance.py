"""How the goal and the style reward share a run's returns (not a test; a diagnostic).

Loads a training run's ``checkpoint.pt``, plays ``--rollouts`` rollouts of its stochastic policy
(the training envs, the run's own discriminator) and prints the spread (std) of each reward's
lambda-return (``gamma * lam`` discounting inside each rollout, V = 0): the weight each reward
has in a one-critic PPO's advantages. A style share that falls as the knock's returns grow is the
balance that ``ppo.style_share`` (two value heads) holds fixed.

    python benchmarks/reward_balance.py runs/hmamp --rollouts 4
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hmamp import config as config_io  # noqa: E402
from hmamp.learn.config import TrainConfig  # noqa: E402
from hmamp.learn.train import make_runner  # noqa: E402


def lambda_returns(rewards: torch.Tensor, dones: torch.Tensor, discount: float) -> torch.Tensor:
    """(T, N, 1) sum_k discount^k r_{t+k} up to the episode's end or the rollout's."""
    acc, out = torch.zeros_like(rewards[0]), torch.zeros_like(rewards)
    for t in reversed(range(rewards.shape[0])):
        acc = rewards[t] + discount * (1.0 - dones[t].float()) * acc
        out[t] = acc
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a training run folder (config.yaml, checkpoint.pt)")
    ap.add_argument("--rollouts", type=int, default=4)
    args = ap.parse_args()
    cfg = config_io.override(config_io.load(TrainConfig, args.run / "config.yaml"), ["env.threads=1", "torch_threads=1"])
    if cfg.style_weight <= 0:
        sys.exit("hmamp: error: the run has no style reward (style_weight 0)")
    runner = make_runner(cfg, progress=False)
    runner.load(args.run / "checkpoint.pt")
    discount = cfg.ppo.gamma * cfg.ppo.lam
    goal, style = [], []
    for _ in range(args.rollouts):
        runner.collect()
        st = runner.alg.storage
        g = runner.reward_scale * cfg.goal_weight * runner.last_rollout["goal"].unsqueeze(-1)
        s = runner.alg.style_rewards if runner.alg.style_share > 0 else st.rewards - g
        goal.append(lambda_returns(g, st.dones, discount))
        style.append(lambda_returns(s, st.dones, discount))
        st.clear()
    g_std, s_std = float(torch.cat(goal).std()), float(torch.cat(style).std())
    print(f"{args.run} at iteration {runner.iteration} ({runner.total_steps} env steps): lambda-return std "
          f"goal {g_std:.2f}, style {s_std:.2f}; style share {s_std / (g_std + s_std):.2f}; "
          f"training success {runner.episodes.means().get('episode/success', float('nan')):.2f}")


if __name__ == "__main__":
    main()
