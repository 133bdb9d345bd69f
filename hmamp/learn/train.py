"""Building a run from its config, and run folders: start, resume, read the config back.

A run folder holds ``config.yaml`` (the full :class:`TrainConfig`), ``checkpoint.pt`` (atomic),
TensorBoard events, ``metrics.csv`` (the same scalars, one row per iteration) and, at the end,
``policy.pt``. Across processes (torchrun, :mod:`hmamp.learn.distributed`) every rank builds
its runner from the same config and rank 0 alone writes the folder.
"""

from __future__ import annotations

import dataclasses
import os
import random
from pathlib import Path

import numpy as np
import torch

from hmamp import config as config_io
from hmamp.errors import UserError
from hmamp.fileio import ensure_writable_dir
from hmamp.learn import distributed
from hmamp.learn.config import TrainConfig, validate
from hmamp.learn.logger import METRICS_FILE, MetricsCSV
from hmamp.learn.runner import CHECKPOINT_FILE, AMPRunner
from hmamp.motion.clip import reference_clips
from hmamp.motion.retime import cap_head_speed
from hmamp.tasks import make_env

CONFIG_FILE = "config.yaml"


def resolve_device(name: str) -> str:
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise UserError("CUDA is not available on this machine", "device")
    return name


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def make_runner(cfg: TrainConfig, out_dir: str | Path | None = None, progress: bool = True) -> AMPRunner:
    """Validate ``cfg`` (once), load its clips (once), build its env and the runner on them;
    under torchrun this joins the other processes, and rank ``r`` is seeded ``cfg.seed + r``."""
    validate(cfg)
    ranks, device = distributed.setup(resolve_device(cfg.device))
    torch.set_num_threads(cfg.torch_threads or min(os.cpu_count() or 1, 8))
    seed = cfg.seed + ranks.rank
    seed_everything(seed)
    needs_clips = cfg.style_weight > 0 or cfg.bc.steps > 0 or cfg.bc.anchor_steps > 0 or cfg.env.start_pose_fraction > 0
    clips = reference_clips(cfg.motion.clips, cfg.motion.upswing_height) if needs_clips else []
    clips = [cap_head_speed(c, cfg.motion.speed_cap) for c in clips]
    # the strike's time budget uses exactly PPO's discount
    env = make_env(dataclasses.replace(cfg.env, reward_gamma=cfg.ppo.gamma), seed=seed)
    env.signals = False  # evaluation's per-step physics figures: the learner reads none of them
    if cfg.env.start_pose_fraction > 0:  # reference state initialisation from the clips
        env.use_reference_starts(clips, cfg.motion.time_scale)
    return AMPRunner(cfg, env, clips, device, out_dir, progress, ranks)


def start_run(cfg: TrainConfig, out_dir: str | Path, progress: bool = True) -> AMPRunner:
    """A new run in ``out_dir`` (refuses a folder that already holds a run: use ``--resume``)."""
    out = Path(out_dir)
    if (out / CONFIG_FILE).exists() or (out / CHECKPOINT_FILE).exists():
        raise UserError("run folder already holds a run; use --resume or another --out", str(out))
    runner = make_runner(cfg, out, progress)  # bad options fail here, before the folder is made
    distributed.barrier(runner.ranks)  # every rank has checked the folder
    if runner.ranks.is_main:
        ensure_writable_dir(out)
        config_io.save(cfg, out / CONFIG_FILE)
    return runner


def resume_run(out_dir: str | Path, num_iterations: int | None = None, progress: bool = True) -> AMPRunner:
    """Continue the run in ``out_dir`` from its last checkpoint (or from scratch if none was written)."""
    out = Path(out_dir)
    cfg = load_config(out / CONFIG_FILE)
    if num_iterations is not None:
        cfg.num_iterations = num_iterations
    runner = make_runner(cfg, out, progress)
    distributed.barrier(runner.ranks)  # every rank has read the config
    if runner.ranks.is_main:
        for stray in out.glob(f".{CHECKPOINT_FILE}.*.tmp"):  # a checkpoint write cut by a kill
            stray.unlink()
        if num_iterations is not None:
            config_io.save(cfg, out / CONFIG_FILE)
    if (out / CHECKPOINT_FILE).exists():  # every rank loads the one rank 0 wrote
        runner.load(out / CHECKPOINT_FILE)
    if runner.ranks.is_main:
        MetricsCSV(out / METRICS_FILE, keep_until=runner.iteration)  # drop rows logged after the checkpoint
    return runner


def load_config(path: Path) -> TrainConfig:
    """A run's ``config.yaml``; one written before a field was removed is refused, naming it."""
    try:
        return config_io.load(TrainConfig, path)
    except TypeError as e:  # a required field is missing from the file
        raise UserError(f"incomplete config: {e}", str(path)) from None
