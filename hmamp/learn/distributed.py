"""Training across processes: ``torchrun --nproc_per_node K -m hmamp train ...``.

Each process (a rank) steps its own envs (seeded ``seed + rank``) on its own device. After every
backward pass the gradients of the actor and critic (rsl-rl's PPO, which takes our :class:`Ranks`
as its ``multi_gpu_cfg``), of the discriminator and of the cloning anchor are averaged over the
ranks, so the K ranks take the step one process would take on their K rollouts together. The
running observation normalisers merge the ranks' batches themselves (rsl-rl's
``EmpiricalNormalization`` does so whenever ``torch.distributed`` is initialised). Rank 0
broadcasts the parameters at the start and alone writes the run folder.

The setting is read from torchrun's environment variables ``WORLD_SIZE``, ``RANK`` and
``LOCAL_RANK``; with ``WORLD_SIZE`` unset or 1 nothing here does anything. Backend: gloo on
CPUs, nccl on CUDA (each rank on ``cuda:LOCAL_RANK``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import torch
import torch.distributed as dist
from rsl_rl.utils import reduce_gradients_in_buckets

from hmamp.errors import UserError

BUCKET_MB = 25.0  # MB per all-reduce of packed gradients (rsl-rl's default)


@dataclass(frozen=True)
class Ranks:
    """This process's place among the training processes (``world_size`` 1: the only one)."""

    rank: int = 0
    local_rank: int = 0
    world_size: int = 1

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        """Whether this process writes the run folder (rank 0)."""
        return self.rank == 0

    def rsl_rl_cfg(self) -> dict[str, int] | None:
        """rsl-rl's ``multi_gpu_cfg`` (``None`` for one process)."""
        if not self.enabled:
            return None
        return {"global_rank": self.rank, "local_rank": self.local_rank, "world_size": self.world_size}


SINGLE = Ranks()


def from_env(environ: Mapping[str, str] = os.environ) -> Ranks:
    """The ranks torchrun set in ``environ`` (:data:`SINGLE` without ``WORLD_SIZE``)."""
    try:
        world = int(environ.get("WORLD_SIZE", "1"))
        rank = int(environ.get("RANK", "0"))
        local = int(environ.get("LOCAL_RANK", str(rank)))
    except ValueError:
        raise UserError("WORLD_SIZE, RANK and LOCAL_RANK must be integers", "environment") from None
    if world < 1 or not (0 <= rank < world and 0 <= local < world):
        raise UserError(f"need 0 <= RANK, LOCAL_RANK < WORLD_SIZE (got {rank}, {local}, {world})", "environment")
    return Ranks(rank, local, world) if world > 1 else SINGLE


def setup(device: str) -> tuple[Ranks, str]:
    """This process's ranks and device; initialises the process group when torchrun started K > 1
    processes (once; a group already initialised, e.g. by a test, is used as it is)."""
    initialised = dist.is_available() and dist.is_initialized()
    if initialised:
        rank = dist.get_rank()
        ranks = Ranks(rank, int(os.environ.get("LOCAL_RANK", rank)), dist.get_world_size())
    else:
        ranks = from_env()
    if not ranks.enabled:
        return ranks, device
    if device.startswith("cuda"):
        if device not in ("cuda", f"cuda:{ranks.local_rank}"):
            raise UserError(f"across processes each takes cuda:LOCAL_RANK; set device=cuda, not {device}", "device")
        if ranks.local_rank >= torch.cuda.device_count():
            raise UserError(f"LOCAL_RANK {ranks.local_rank} but {torch.cuda.device_count()} CUDA devices", "device")
        device = f"cuda:{ranks.local_rank}"
        torch.cuda.set_device(device)
    if not initialised:
        backend = "nccl" if device.startswith("cuda") else "gloo"
        if not dist.is_available() or not dist.is_backend_available(backend):
            raise UserError(f"this torch build has no {backend} backend for training across processes", "torchrun")
        dist.init_process_group(backend, rank=ranks.rank, world_size=ranks.world_size)
    return ranks, device


def close() -> None:
    """Leave the process group (if one was joined)."""
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def barrier(ranks: Ranks) -> None:
    """Wait until every rank gets here (e.g. has read the run folder before rank 0 writes it)."""
    if ranks.enabled:
        dist.barrier()


def average_gradients(params: Iterable[torch.nn.Parameter], ranks: Ranks) -> None:
    """Replace each gradient by its mean over the ranks (parameters without one are skipped:
    they must be the same ones on every rank)."""
    if ranks.enabled:
        reduce_gradients_in_buckets(params, ranks.world_size, BUCKET_MB)


def broadcast(modules: Iterable[torch.nn.Module], ranks: Ranks) -> None:
    """Rank 0's parameters and buffers (normalisers included) into every rank's ``modules``."""
    if ranks.enabled:
        for module in modules:
            for tensor in module.state_dict().values():
                dist.broadcast(tensor, src=0)


def standardize(x: torch.Tensor, ranks: Ranks) -> torch.Tensor:
    """``(x - mean) / (std + 1e-8)`` with the mean and (unbiased) std of all ranks' ``x`` together
    (rsl-rl's advantage normalisation, over the whole batch)."""
    if not ranks.enabled:
        return (x - x.mean()) / (x.std() + 1e-8)
    sums = torch.stack([x.sum().double(), torch.tensor(x.numel(), dtype=torch.float64, device=x.device)])
    dist.all_reduce(sums)
    mean = sums[0] / sums[1]
    square = (x.double() - mean).square().sum()
    dist.all_reduce(square)
    std = torch.sqrt(square / (sums[1] - 1))
    return ((x - mean.to(x.dtype)) / (std.to(x.dtype) + 1e-8)).to(x.dtype)


def gather(obj: Any, ranks: Ranks) -> list[Any]:
    """Every rank's ``obj`` (picklable), in rank order, on every rank."""
    if not ranks.enabled:
        return [obj]
    out: list[Any] = [None] * ranks.world_size
    dist.all_gather_object(out, obj)
    return out


def mean_stats(stats: dict[str, float], ranks: Ranks) -> dict[str, float]:
    """An iteration's scalars over the ranks: each key's mean over the ranks that have it (an
    episode statistic may be missing where no episode ended), throughputs (``perf/``) summed."""
    if not ranks.enabled:
        return stats
    every = gather(stats, ranks)
    out: dict[str, float] = {}
    for key in dict.fromkeys(k for s in every for k in s):
        values = [s[key] for s in every if key in s]
        if not all(isinstance(v, (int, float)) for v in values):
            out[key] = values[0]
        elif key.startswith("perf/"):
            out[key] = float(sum(values))
        else:
            out[key] = float(sum(values) / len(values))
    return out
