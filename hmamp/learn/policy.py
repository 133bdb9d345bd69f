"""The exported, deterministic policy: a small weights-only ``policy.pt`` and its loader.

``policy.pt`` holds the actor MLP's weights, the observation normaliser (mean, std, eps), the
observation layout ``[[name, size], ...]`` the policy was trained on, and the training config.
Evaluation, demos and the robot driver load it with :func:`load_policy`::

    policy = load_policy("runs/x/policy.pt", obs_layout=env.obs_layout)
    actions = policy.act(obs)          # (N, obs_dim) float32 -> (N, 7) float32, mean action
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from rsl_rl.modules import MLP, EmpiricalNormalization

from hmamp.errors import UserError
from hmamp.learn.checkpoint import Layout, check_layout, layout_list, load_checkpoint, load_torch, save_torch

POLICY_FORMAT = "hmamp-policy"
POLICY_VERSION = 1


class Policy:
    """Deterministic policy ``a = MLP((obs - mean) / (std + eps))``.

    Attributes:
        obs_layout: ``((name, size), ...)`` of the observation vector it expects.
        obs_dim, action_dim: sizes of its input and output.
        config: the training config (plain dict) it came from.
    """

    def __init__(self, data: dict, where: str = "policy") -> None:
        try:
            self.obs_layout: tuple[tuple[str, int], ...] = tuple((str(n), int(s)) for n, s in data["obs_layout"])
            self.obs_dim = int(data["obs_dim"])
            self.action_dim = int(data["action_dim"])
            self.hidden_dims = [int(h) for h in data["hidden_dims"]]
            self.activation = str(data["activation"])
            self.config: dict[str, Any] = dict(data.get("config") or {})
            # building the MLP initialises weights from torch's global RNG; loading a policy must not
            # move a training run's random stream (the time-to-skill benchmark loads one mid-run)
            with torch.random.fork_rng(devices=[]):
                self.mlp = MLP(self.obs_dim, self.action_dim, self.hidden_dims, self.activation)
            self.mlp.load_state_dict(data["mlp"])
            self.obs_mean = data["obs_mean"].float().reshape(1, -1)
            self.obs_std = data["obs_std"].float().reshape(1, -1)
            self.obs_eps = float(data["obs_eps"])
        except (KeyError, TypeError, ValueError, RuntimeError) as e:
            raise UserError(f"malformed policy file: {str(e).splitlines()[0][:120]}", where) from None
        if sum(s for _, s in self.obs_layout) != self.obs_dim or self.obs_mean.shape[1] != self.obs_dim:
            raise UserError("malformed policy file: layout and sizes disagree", where)
        self.mlp.eval()

    @torch.no_grad()
    def act_torch(self, obs: torch.Tensor) -> torch.Tensor:
        return self.mlp((obs.float() - self.obs_mean) / (self.obs_std + self.obs_eps))

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Mean actions (N, action_dim) float32 for observations (N, obs_dim) (or one (obs_dim,))."""
        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        x = x.reshape(1, -1) if single else x
        if x.ndim != 2 or x.shape[1] != self.obs_dim:
            raise UserError(f"observation has shape {tuple(np.shape(obs))}, expected (N, {self.obs_dim})", "policy.act")
        a = self.act_torch(torch.from_numpy(x)).numpy()
        return a[0] if single else a


def export_policy(
    path: str | Path,
    mlp: torch.nn.Module,
    obs_mean: torch.Tensor,
    obs_std: torch.Tensor,
    obs_eps: float,
    obs_layout: Layout,
    hidden_dims: list[int] | tuple[int, ...],
    activation: str,
    action_dim: int,
    config: dict | None = None,
) -> None:
    """Write ``policy.pt`` atomically (weights only, loadable with ``weights_only=True``)."""
    save_torch(path, policy_data(mlp.state_dict(), obs_mean, obs_std, obs_eps, obs_layout, hidden_dims, activation,
                                 action_dim, config))


def policy_data(
    mlp_state: dict[str, torch.Tensor],
    obs_mean: torch.Tensor,
    obs_std: torch.Tensor,
    obs_eps: float,
    obs_layout: Layout,
    hidden_dims: list[int] | tuple[int, ...],
    activation: str,
    action_dim: int,
    config: dict | None = None,
) -> dict:
    """The plain dict stored in ``policy.pt``."""
    layout = layout_list(obs_layout)
    return {
        "format": POLICY_FORMAT,
        "version": POLICY_VERSION,
        "obs_layout": layout,
        "obs_dim": sum(s for _, s in layout),
        "action_dim": int(action_dim),
        "hidden_dims": [int(h) for h in hidden_dims],
        "activation": activation,
        "mlp": {k: v.detach().cpu().clone() for k, v in mlp_state.items()},
        "obs_mean": obs_mean.detach().cpu().float().reshape(-1).clone(),
        "obs_std": obs_std.detach().cpu().float().reshape(-1).clone(),
        "obs_eps": float(obs_eps),
        "config": config or {},
    }


def load_policy(path: str | Path, obs_layout: Layout | None = None) -> Policy:
    """Load ``policy.pt``; with ``obs_layout`` given, refuse a policy trained on another layout."""
    data = load_torch(path, "policy")
    if data.get("format") != POLICY_FORMAT:
        raise UserError("not an hmamp policy file", str(path))
    if data.get("version") != POLICY_VERSION:
        raise UserError(f"unsupported policy version {data.get('version')!r}", str(path))
    policy = Policy(data, str(path))
    if obs_layout is not None:
        check_layout(policy.obs_layout, obs_layout, str(path))
    return policy


def policy_from_checkpoint(path: str | Path, obs_layout: Layout | None = None) -> Policy:
    """The deterministic policy inside a training checkpoint (``checkpoint.pt`` of a run)."""
    state = load_checkpoint(path, obs_layout)
    try:
        actor = state["ppo"]["actor_state_dict"]
        ppo = state["config"]["ppo"]
        layout = state["obs_layout"]
        dim = sum(int(s) for _, s in layout)
        mlp = {k[len("mlp."):]: v for k, v in actor.items() if k.startswith("mlp.")}
        if ppo["obs_normalization"]:
            mean, std = actor["obs_normalizer._mean"], actor["obs_normalizer._std"]
            eps = EmpiricalNormalization(1).eps  # rsl-rl's default, which the trainer uses
        else:
            mean, std, eps = torch.zeros(dim), torch.ones(dim), 0.0
        last_layer = max(int(k.split(".")[0]) for k in mlp)
        action_dim = int(mlp[f"{last_layer}.bias"].shape[0])
        data = policy_data(mlp, mean, std, eps, layout, ppo["actor_hidden_dims"], ppo["activation"], action_dim,
                           state["config"])
    except (KeyError, TypeError, ValueError) as e:
        raise UserError(f"malformed checkpoint: {str(e).splitlines()[0][:120]}", str(path)) from None
    return Policy(data, str(path))
