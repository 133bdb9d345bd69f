"""Training checkpoints: atomic ``torch.save``, ``torch.load(weights_only=True)``, layout checks.

A checkpoint is a plain dict of tensors, numbers, strings, lists and dicts (no pickled objects),
so that a file from anyone can be loaded safely. It is written to a temporary file beside the
destination and renamed onto it: a run killed mid-write leaves the previous checkpoint intact.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

from hmamp.errors import UserError
from hmamp.fileio import atomic_path

CHECKPOINT_FORMAT = "hmamp-checkpoint"
CHECKPOINT_VERSION = 1

Layout = Sequence[tuple[str, int]] | Sequence[Sequence[Any]]


def layout_list(layout: Layout) -> list[list]:
    """An observation layout ``((name, size), ...)`` as a plain ``[[name, size], ...]`` list."""
    return [[str(name), int(size)] for name, size in layout]


def check_layout(saved: Layout, expected: Layout, where: str) -> None:
    """Raise a one-line UserError when two observation layouts differ."""
    a, b = layout_list(saved), layout_list(expected)
    if a == b:
        return
    diff = next((f"{x[0]}[{x[1]}] vs {y[0]}[{y[1]}]" for x, y in zip(a, b) if x != y), None)
    if diff is None:
        diff = f"{sum(s for _, s in a)} vs {sum(s for _, s in b)} values"
    raise UserError(f"observation layout differs from this environment's ({diff})", where)


def save_torch(path: str | Path, obj: dict) -> None:
    """``torch.save`` to ``path`` atomically (temporary file + rename)."""
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


def load_torch(path: str | Path, kind: str) -> dict:
    """``torch.load(weights_only=True)`` with file problems turned into one-line UserErrors."""
    p = Path(path)
    if not p.is_file():
        raise UserError(f"{kind} not found", str(p))
    try:
        obj = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as e:  # corrupted, truncated, or holding pickled objects
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise UserError(f"cannot read {kind}: {first[:160]}", str(p)) from None
    if not isinstance(obj, dict):
        raise UserError(f"not an hmamp {kind}", str(p))
    return obj


def save_checkpoint(path: str | Path, state: dict) -> None:
    """Write a training checkpoint (``state`` from :meth:`AMPRunner.state_dict`) atomically."""
    save_torch(path, {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **state})


def load_checkpoint(path: str | Path, obs_layout: Layout | None = None) -> dict:
    """Read a training checkpoint; refuse other files and, if given, a different ``obs_layout``."""
    state = load_torch(path, "checkpoint")
    if state.get("format") != CHECKPOINT_FORMAT:
        raise UserError("not an hmamp training checkpoint", str(path))
    if state.get("version") != CHECKPOINT_VERSION:
        raise UserError(f"unsupported checkpoint version {state.get('version')!r}", str(path))
    if obs_layout is not None:
        check_layout(state["obs_layout"], obs_layout, str(path))
    return state


def rng_state() -> dict:
    """The torch, numpy (legacy global) and Python RNG states, as weights-only-loadable values."""
    np_state = np.random.get_state(legacy=False)
    return {
        "torch": torch.get_rng_state(),
        "numpy": {
            "key": torch.from_numpy(np_state["state"]["key"].astype(np.int64)),
            "pos": int(np_state["state"]["pos"]),
            "has_gauss": int(np_state["has_gauss"]),
            "gauss": float(np_state["gauss"]),
        },
        "python": list(random.getstate()[1]),
    }


def set_rng_state(state: dict) -> None:
    """Restore what :func:`rng_state` captured."""
    torch.set_rng_state(state["torch"])
    n = state["numpy"]
    np.random.set_state(
        {
            "bit_generator": "MT19937",
            "state": {"key": n["key"].numpy().astype(np.uint32), "pos": n["pos"]},
            "has_gauss": n["has_gauss"],
            "gauss": n["gauss"],
        }
    )
    random.setstate((3, tuple(state["python"]), None))
