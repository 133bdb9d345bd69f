"""The one adapter between a training run and the deploy package.

Everything here that knows how runs and policies are stored (``hmamp.learn``, ``hmamp.eval``)
goes through :func:`load_trained`, so that a refactor of those packages is met in one place.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from hmamp.errors import UserError
from hmamp.eval.evaluate import find_policy_file, load_policy_file


@dataclass
class TrainedPolicy:
    """What export needs from a run: the actor and its normaliser, layout, config, provenance."""

    mlp: torch.nn.Module  # (N, obs_dim) normalised observation -> (N, action_dim) mean action
    obs_mean: torch.Tensor  # (obs_dim,)
    obs_std: torch.Tensor  # (obs_dim,)
    obs_eps: float
    obs_layout: tuple[tuple[str, int], ...]
    action_dim: int
    config: dict[str, Any]  # the run's training config (plain data)
    source: Path  # the policy file read
    commit: str | None  # the code commit the run was trained at, when the run records it
    config_hash: str  # sha256 of the training config, canonical JSON

    def act(self, obs) -> Any:
        """Torch reference actions (N, action_dim) float32 numpy for observations (N, obs_dim)."""
        x = torch.as_tensor(obs, dtype=torch.float32)
        with torch.no_grad():
            return self.mlp((x - self.obs_mean) / (self.obs_std + self.obs_eps)).numpy()


def _commit(run_dir: Path, config: dict) -> str | None:
    for key in ("commit", "git_commit"):
        if isinstance(config.get(key), str):
            return config[key]
    prov = run_dir / "PROVENANCE.md"
    if prov.is_file():
        m = re.search(r"commit `([0-9a-f]{7,40})`", prov.read_text(errors="replace"))
        if m:
            return m.group(1)
    return None


def config_hash(config: dict) -> str:
    """sha256 of ``config`` as canonical JSON (sorted keys, no spaces)."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def load_trained(run_dir: str | Path) -> TrainedPolicy:
    """The policy of a run folder (its ``policy.pt``, else its newest checkpoint), as plain parts."""
    run = Path(run_dir)
    path = find_policy_file(run)
    policy = load_policy_file(path, None)
    try:
        mlp = policy.mlp.eval()
        layout = tuple((str(n), int(s)) for n, s in policy.obs_layout)
        return TrainedPolicy(
            mlp=mlp, obs_mean=policy.obs_mean.reshape(-1), obs_std=policy.obs_std.reshape(-1),
            obs_eps=float(policy.obs_eps), obs_layout=layout, action_dim=int(policy.action_dim),
            config=dict(policy.config or {}), source=path, commit=_commit(run, policy.config or {}),
            config_hash=config_hash(policy.config or {}),
        )
    except AttributeError as e:
        raise UserError(f"policy lacks {e.name!r}: not a policy this exporter knows", str(path)) from None
