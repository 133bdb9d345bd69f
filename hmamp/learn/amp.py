"""Adversarial Motion Prior: discriminator, its least-squares loss, the style reward, a replay buffer.

The discriminator scores a window of ``H + 1`` consecutive 50 Hz AMP feature frames (``s`` = the
first ``H`` frames, ``s'`` = the last ``H``), flattened to one vector. Reference windows come from
:class:`hmamp.motion.dataset.MotionDataset`, policy windows from a replay buffer of recent rollouts.

Loss (LSGAN with a gradient penalty on the reference inputs)::

    E_ref[(D - 1)^2] + E_pol[(D + 1)^2] + (w_gp / 2) * E_ref[||grad_x D||^2]

Style reward: ``r_s = max(0, 1 - gamma_d * (D - 1)^2)`` with ``gamma_d = 0.25``, in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch
import torch.nn as nn
from rsl_rl.modules import MLP, EmpiricalNormalization

from hmamp.learn import distributed
from hmamp.learn.config import AMPConfig


def style_reward(d: torch.Tensor, gamma_d: float = 0.25) -> torch.Tensor:
    """Style reward ``max(0, 1 - gamma_d (D - 1)^2)`` from discriminator outputs ``d`` (any shape)."""
    return torch.clamp(1.0 - gamma_d * (d - 1.0).square(), min=0.0)


class Discriminator(nn.Module):
    """MLP ``D(window)`` with a running input normaliser shared by reference and policy samples.

    Args:
        input_dim: length of a flattened window, ``(H + 1) * FEATURE_DIM``.
        hidden_dims: hidden layer sizes (the paper: [1024, 512]).
        activation: hidden activation (rsl_rl name, e.g. ``"elu"``).
        normalize: whether to normalise the inputs with running mean/std.
    """

    def __init__(
        self,
        input_dim: int,
        hidden_dims: tuple[int, ...] | list[int] = (1024, 512),
        activation: str = "elu",
        normalize: bool = True,
    ) -> None:
        super().__init__()
        self.input_dim = input_dim
        self.normalize = normalize
        self.normalizer = EmpiricalNormalization(input_dim)
        hidden = list(hidden_dims)
        self.trunk = MLP(input_dim, hidden[-1], hidden[:-1], activation, last_activation=activation)
        self.head = nn.Linear(hidden[-1], 1)

    def normalized(self, x: torch.Tensor) -> torch.Tensor:
        """Inputs as the network sees them (normalised when enabled)."""
        return self.normalizer(x) if self.normalize else x

    def score(self, x_normalized: torch.Tensor) -> torch.Tensor:
        """``D`` of already-normalised inputs, shape ``(N,)``."""
        return self.head(self.trunk(x_normalized)).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``D`` of raw flattened windows ``x`` (N, input_dim), shape ``(N,)``."""
        return self.score(self.normalized(x))

    def update_normalization(self, *batches: torch.Tensor) -> None:
        if self.normalize:
            for b in batches:
                self.normalizer.update(b)

    def param_groups(self, weight_decay_trunk: float, weight_decay_head: float) -> list[dict]:
        """Optimizer parameter groups: separate weight decay on the trunk and on the output layer."""
        return [
            {"params": list(self.trunk.parameters()), "weight_decay": weight_decay_trunk},
            {"params": list(self.head.parameters()), "weight_decay": weight_decay_head},
        ]


@dataclass
class DiscLoss:
    """Terms of one discriminator loss evaluation (``total`` carries the graph, the rest are detached)."""

    total: torch.Tensor
    ref: torch.Tensor  # E_ref[(D - 1)^2]
    policy: torch.Tensor  # E_pol[(D + 1)^2]
    grad_penalty: torch.Tensor  # E_ref[||grad_x D||^2] (before the w_gp / 2 factor)
    d_ref: torch.Tensor  # mean D on reference samples
    d_policy: torch.Tensor  # mean D on policy samples
    stepped: float = 1.0  # 1 if the gradient step was taken (AMP.max_margin), else 0


def disc_loss(disc: Discriminator, ref: torch.Tensor, policy: torch.Tensor, w_gp: float) -> DiscLoss:
    """Least-squares GAN loss with the gradient penalty on (normalised) reference inputs.

    The penalty is taken with respect to the normalised input, i.e. the input of the MLP, so that
    its scale does not depend on the units of the features.
    """
    x_ref = disc.normalized(ref).detach().requires_grad_(True)
    d_ref = disc.score(x_ref)
    d_pol = disc(policy)
    loss_ref = (d_ref - 1.0).square().mean()
    loss_pol = (d_pol + 1.0).square().mean()
    if w_gp > 0.0:
        (grad,) = torch.autograd.grad(d_ref.sum(), x_ref, create_graph=True)
        gp = grad.square().sum(dim=-1).mean()
    else:
        gp = torch.zeros((), device=ref.device)
    total = loss_ref + loss_pol + 0.5 * w_gp * gp
    return DiscLoss(total, loss_ref.detach(), loss_pol.detach(), gp.detach(), d_ref.detach().mean(), d_pol.detach().mean())


class PolicyReplayBuffer:
    """Ring buffer of the most recent policy windows (flattened), sampled uniformly.

    Args:
        capacity: number of windows kept.
        dim: length of one flattened window.
    """

    def __init__(self, capacity: int, dim: int, device: str = "cpu") -> None:
        if capacity < 1:
            raise ValueError("replay buffer capacity must be >= 1")
        self.data = torch.zeros(capacity, dim, device=device)
        self.pad = torch.zeros(capacity, dtype=torch.int64, device=device)  # padded leading frames
        self.capacity = capacity
        self.size = 0
        self.cursor = 0

    def insert(self, x: torch.Tensor, pad: torch.Tensor | None = None) -> None:
        """Append windows ``x`` (n, dim), with their padded leading frames ``pad`` (n,) (default 0);
        the oldest are overwritten once full."""
        x = x.reshape(-1, self.data.shape[1])
        n = x.shape[0]
        pad = torch.zeros(n, dtype=torch.int64, device=x.device) if pad is None else pad.reshape(-1).long()
        if n >= self.capacity:
            self.data.copy_(x[-self.capacity :])
            self.pad.copy_(pad[-self.capacity :])
            self.cursor, self.size = 0, self.capacity
            return
        idx = (self.cursor + torch.arange(n, device=self.data.device)) % self.capacity
        self.data[idx] = x.to(self.data.device)
        self.pad[idx] = pad.to(self.data.device)
        self.cursor = (self.cursor + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, n: int, return_pad: bool = False):
        """``n`` windows drawn uniformly (with replacement) from what is stored (and their ``pad``)."""
        if self.size == 0:
            raise RuntimeError("replay buffer is empty")
        idx = torch.randint(0, self.size, (n,), device=self.data.device)
        return (self.data[idx], self.pad[idx]) if return_pad else self.data[idx]


class AMP:
    """The discriminator side of AMP: style rewards for rollouts and discriminator updates.

    Args:
        window_frames: ``H + 1``, frames per window.
        feature_dim: features per frame (``FEATURE_DIM``).
        sample_reference: callable ``n -> (n, H + 1, feature_dim)`` tensor of reference windows
            (``MotionDataset.sample``); ``(n, pad) ->`` the same, padded, with ``cfg.pad_reference``.
        cfg: the discriminator's settings (:class:`hmamp.learn.config.AMPConfig`, the one place
            their defaults live): sizes, rates, ``w_gp``, steps, batch, replay, ``gamma_d``,
            ``pad_reference`` (each reference batch padded as the policy batch is: an episode's
            first ``H`` windows repeat its first frame, and without the same on the reference
            side that padding alone marks them as the policy's), ``max_margin`` (a step whose
            batch D already tells apart by more than this is skipped, the margin averaged over
            the ranks).
        ranks: the training processes; the gradients are averaged over them
            (:mod:`hmamp.learn.distributed`), each rank drawing its own batches.
    """

    def __init__(self, window_frames: int, feature_dim: int, sample_reference: Callable[..., torch.Tensor],
                 cfg: AMPConfig | None = None, device: str = "cpu", ranks: distributed.Ranks = distributed.SINGLE) -> None:
        cfg = cfg or AMPConfig()
        self.input_dim = window_frames * feature_dim
        self.sample_reference = sample_reference
        self.disc = Discriminator(self.input_dim, cfg.hidden_dims, cfg.activation, cfg.normalize_inputs).to(device)
        # Start the normaliser on reference data so the very first style rewards are meaningful.
        self.disc.update_normalization(sample_reference(4096).reshape(4096, -1).to(device, torch.float32))
        self.optimizer = torch.optim.Adam(self.disc.param_groups(cfg.weight_decay_trunk, cfg.weight_decay_head),
                                          lr=cfg.learning_rate)
        self.replay = PolicyReplayBuffer(cfg.replay_size, self.input_dim, device)
        self.grad_penalty = cfg.grad_penalty
        self.num_updates = cfg.num_updates
        self.batch_size = cfg.batch_size
        self.gamma_d = cfg.gamma_d
        self.device = device
        self.pad_reference = cfg.pad_reference
        self.ranks = ranks
        self.max_margin = cfg.max_margin

    @torch.no_grad()
    def style_reward(self, windows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(r_s, D)`` for windows (N, H + 1, F) or (N, input_dim), with the current discriminator."""
        d = self.disc(windows.reshape(windows.shape[0], -1).to(self.device))
        return style_reward(d, self.gamma_d), d

    def record(self, windows: torch.Tensor, pad: torch.Tensor | None = None) -> None:
        """Store policy windows for later discriminator updates, with how many of their leading
        frames are an episode start's padding (``pad`` (N,), default none)."""
        self.replay.insert(windows.reshape(windows.shape[0], -1).to(self.device), pad)

    def update(self) -> dict[str, float]:
        """``num_updates`` gradient steps on reference vs replayed policy windows; mean loss terms."""
        sums = {"disc_loss": 0.0, "disc_loss_ref": 0.0, "disc_loss_policy": 0.0, "grad_penalty": 0.0, "D_ref": 0.0,
                "D_policy": 0.0, "stepped": 0.0}
        if self.replay.size == 0 or self.num_updates == 0:
            return {}
        self.disc.train()
        for _ in range(self.num_updates):
            pol, pad = self.replay.sample(self.batch_size, return_pad=True)
            ref = self.sample_reference(self.batch_size, pad) if self.pad_reference else self.sample_reference(self.batch_size)
            terms = self.train_step(ref.reshape(self.batch_size, -1).to(self.device, torch.float32), pol)
            for key, value in (
                ("disc_loss", terms.total.detach()),
                ("disc_loss_ref", terms.ref),
                ("disc_loss_policy", terms.policy),
                ("grad_penalty", terms.grad_penalty),
                ("D_ref", terms.d_ref),
                ("D_policy", terms.d_policy),
                ("stepped", terms.stepped),
            ):
                sums[key] += float(value)
        return {k: v / self.num_updates for k, v in sums.items()}

    def train_step(self, ref: torch.Tensor, policy: torch.Tensor) -> DiscLoss:
        """One gradient step on flattened reference and policy windows (n, input_dim), unless D
        already tells them apart by more than ``max_margin``; then the normaliser takes both batches."""
        terms = disc_loss(self.disc, ref, policy, self.grad_penalty)
        if self.max_margin > 0.0:  # the margin is a host sync (and a gather over ranks): only when asked for
            margin = distributed.mean_stats({"margin": float(terms.d_ref - terms.d_policy)}, self.ranks)["margin"]
            terms.stepped = float(margin <= self.max_margin)
        if terms.stepped:
            self.optimizer.zero_grad()
            terms.total.backward()
            distributed.average_gradients(self.disc.parameters(), self.ranks)
            self.optimizer.step()
        self.disc.update_normalization(ref, policy)
        return terms

    def state_dict(self) -> dict:
        return {"disc": self.disc.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.disc.load_state_dict(state["disc"])
        self.optimizer.load_state_dict(state["optimizer"])
