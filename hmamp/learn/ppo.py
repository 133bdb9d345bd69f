"""PPO as rsl-rl-lib has it, built from :class:`PPOConfig`, with the two extensions we need.

* the critic can learn at its own Adam rate (``critic_learning_rate``): one optimizer with two
  parameter groups, made where the algorithm is made;
* :meth:`HammerPPO.update` can leave the actor frozen (after a behaviour-cloning warm start the
  critic first learns the cloned policy's values: PPO's first steps on a random critic's
  advantages undo the clone; measured: knocks 1.00 -> 0.16 in one update).

Across processes (:mod:`hmamp.learn.distributed`) rsl-rl's own multi-GPU code averages the
gradients and the KL; the advantages are normalised with the mean and std of all ranks' rollouts.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict

from hmamp.learn import distributed
from hmamp.learn.config import PPOConfig
from hmamp.learn.exploration import CorrelatedGaussianDistribution

OBS_GROUPS = {"actor": ["policy"], "critic": ["policy"]}


class HammerPPO(PPO):
    """rsl-rl's PPO with a per-network learning rate and an actor that can be frozen."""

    def __init__(self, p: PPOConfig, obs: TensorDict, action_dim: int, num_envs: int, num_steps: int,
                 device: str, ranks: distributed.Ranks = distributed.SINGLE) -> None:
        dist = {"class_name": CorrelatedGaussianDistribution, "init_std": p.init_std,
                "std_range": (p.min_std, p.max_std), "correlation": p.noise_correlation}
        actor = MLPModel(obs, OBS_GROUPS, "actor", action_dim, p.actor_hidden_dims, p.activation,
                         p.obs_normalization, distribution_cfg=dist)
        critic = MLPModel(obs, OBS_GROUPS, "critic", 1, p.critic_hidden_dims, p.activation, p.obs_normalization)
        storage = RolloutStorage("rl", num_envs, num_steps, obs, [action_dim], device)
        super().__init__(
            actor, critic, storage,
            num_learning_epochs=p.num_learning_epochs, num_mini_batches=p.num_mini_batches, clip_param=p.clip_param,
            gamma=p.gamma, lam=p.lam, value_loss_coef=p.value_loss_coef, entropy_coef=p.entropy_coef,
            learning_rate=p.learning_rate, max_grad_norm=p.max_grad_norm, use_clipped_value_loss=p.use_clipped_value_loss,
            schedule=p.schedule, desired_kl=p.desired_kl, device=device, multi_gpu_cfg=ranks.rsl_rl_cfg(),
        )
        self.ranks = ranks
        if p.critic_learning_rate > 0:
            self.optimizer = torch.optim.Adam([{"params": actor.parameters(), "lr": p.learning_rate},
                                               {"params": critic.parameters(), "lr": p.critic_learning_rate}])

    def compute_returns(self, obs: TensorDict) -> None:
        super().compute_returns(obs)
        if self.ranks.enabled and not self.normalize_advantage_per_mini_batch:
            st = self.storage
            st.advantages = distributed.standardize(st.returns - st.values, self.ranks)

    def update(self, freeze_actor: bool = False) -> dict[str, float]:  # type: ignore[override]
        """PPO's update; with ``freeze_actor`` only the critic learns."""
        self.actor.requires_grad_(not freeze_actor)
        try:
            return super().update()
        finally:
            self.actor.requires_grad_(True)
