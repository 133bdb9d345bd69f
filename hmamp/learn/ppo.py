"""PPO as rsl-rl-lib has it, built from :class:`PPOConfig`, with the extensions we need.

* the critic can learn at its own Adam rate (``critic_learning_rate``): one optimizer with two
  parameter groups, made where the algorithm is made;
* :meth:`HammerPPO.update` can leave the actor frozen (after a behaviour-cloning warm start the
  critic first learns the cloned policy's values: PPO's first steps on a random critic's
  advantages undo the clone; measured: knocks 1.00 -> 0.16 in one update);
* a critic with a value head for the goal reward and one for the style reward (``style_share >
  0``, multi-critic as in Mysore et al. 2021 and Vollenweider et al. 2023): each reward's GAE
  advantages are standardised on their own and mixed ``(1 - share) * goal + share * style``, so
  the style keeps its share of the policy gradient however large the knock's returns grow.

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
                 device: str, ranks: distributed.Ranks = distributed.SINGLE, style_share: float = 0.0) -> None:
        dist = {"class_name": CorrelatedGaussianDistribution, "init_std": p.init_std,
                "std_range": (p.min_std, p.max_std), "correlation": p.noise_correlation}
        actor = MLPModel(obs, OBS_GROUPS, "actor", action_dim, p.actor_hidden_dims, p.activation,
                         p.obs_normalization, distribution_cfg=dist)
        heads = 2 if style_share > 0 else 1
        critic = MLPModel(obs, OBS_GROUPS, "critic", heads, p.critic_hidden_dims, p.activation, p.obs_normalization)
        storage = RolloutStorage("rl", num_envs, num_steps, obs, [action_dim], device)
        super().__init__(
            actor, critic, storage,
            num_learning_epochs=p.num_learning_epochs, num_mini_batches=p.num_mini_batches, clip_param=p.clip_param,
            gamma=p.gamma, lam=p.lam, value_loss_coef=p.value_loss_coef, entropy_coef=p.entropy_coef,
            learning_rate=p.learning_rate, max_grad_norm=p.max_grad_norm, use_clipped_value_loss=p.use_clipped_value_loss,
            schedule=p.schedule, desired_kl=p.desired_kl, device=device, multi_gpu_cfg=ranks.rsl_rl_cfg(),
        )
        self.ranks, self.style_share = ranks, style_share
        self.advantage_stats: dict[str, float] = {}
        if style_share > 0:  # values and returns per reward; storage.rewards stays the goal's
            storage.values = torch.zeros(num_steps, num_envs, 2, device=device)
            storage.returns = torch.zeros(num_steps, num_envs, 2, device=device)
        self.style_rewards = torch.zeros(num_steps, num_envs, 1, device=device)
        if p.critic_learning_rate > 0:
            self.optimizer = torch.optim.Adam([{"params": actor.parameters(), "lr": p.learning_rate},
                                               {"params": critic.parameters(), "lr": p.critic_learning_rate}])

    def add_style_rewards(self, rewards: torch.Tensor) -> None:
        """The rollout's style rewards (T, N, 1), after its goal rewards were stored step by step."""
        if self.style_share > 0:
            self.style_rewards = rewards
        else:
            self.storage.rewards += rewards

    def compute_returns(self, obs: TensorDict) -> None:
        st = self.storage
        if self.style_share == 0:
            super().compute_returns(obs)
            if self.ranks.enabled and not self.normalize_advantage_per_mini_batch:
                st.advantages = distributed.standardize(st.returns - st.values, self.ranks)
            return
        goal_rewards = st.rewards
        st.rewards = torch.cat([goal_rewards, self.style_rewards], dim=-1)  # rsl-rl's GAE, per column
        try:
            super().compute_returns(obs)
        finally:
            st.rewards = goal_rewards
        raw = st.returns - st.values
        goal, style = (distributed.standardize(raw[..., i:i + 1], self.ranks) for i in (0, 1))
        st.advantages = distributed.standardize((1 - self.style_share) * goal + self.style_share * style, self.ranks)
        self.advantage_stats = {"ppo/goal_advantage_std": float(raw[..., 0].std()),
                                "ppo/style_advantage_std": float(raw[..., 1].std())}

    def update(self, freeze_actor: bool = False) -> dict[str, float]:  # type: ignore[override]
        """PPO's update; with ``freeze_actor`` only the critic learns."""
        self.actor.requires_grad_(not freeze_actor)
        try:
            return super().update()
        finally:
            self.actor.requires_grad_(True)
