"""``hmamp export RUN_DIR --out policy.onnx``: the policy as ONNX plus a JSON sidecar.

The ONNX graph includes the observation normalisation: ``action = MLP((obs - mean) / (std +
eps))``, input ``obs`` (N, obs_dim) float32, output ``action`` (N, action_dim) float32. The
sidecar (:mod:`hmamp.deploy.sidecar`) holds everything a controller needs. Before anything is
written the graph is run with onnxruntime on random and recorded observations and compared
with the torch policy; a difference above ``PARITY_ATOL + PARITY_RTOL * |action|`` writes nothing.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import logging
import warnings
from pathlib import Path

import numpy as np
import torch

from hmamp.deploy.runtime import session
from hmamp.deploy.sidecar import env_config, sidecar_dict, sidecar_path
from hmamp.deploy.source import TrainedPolicy, load_trained
from hmamp.errors import UserError
from hmamp.fileio import write_bytes, write_json
from hmamp.tasks.hammer.env import HammerEnv
from hmamp.sim.env_config import speed_limited

# |onnx - torch| <= PARITY_ATOL + PARITY_RTOL * |torch| (action units), as numpy.allclose: float32
# in another summation order rounds the actions of 20-40 that random observations reach to ~1e-5
PARITY_ATOL, PARITY_RTOL = 1e-5, 1e-5
INPUT, OUTPUT = "obs", "action"


class _Normalised(torch.nn.Module):
    def __init__(self, trained: TrainedPolicy) -> None:
        super().__init__()
        self.mlp = trained.mlp
        self.register_buffer("mean", trained.obs_mean.reshape(1, -1).float().clone())
        self.register_buffer("denom", (trained.obs_std.reshape(1, -1).float() + trained.obs_eps).clone())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.mlp((obs - self.mean) / self.denom)


def onnx_bytes(trained: TrainedPolicy) -> bytes:
    """The serialised ONNX model (torch's exporter, dynamic batch size)."""
    model = _Normalised(trained).eval()
    dim = sum(s for _, s in trained.obs_layout)
    example = torch.zeros(2, dim)
    logging.getLogger("torch.onnx").setLevel(logging.ERROR)
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        program = torch.onnx.export(
            model, (example,), dynamo=True, input_names=[INPUT], output_names=[OUTPUT],
            dynamic_shapes=({0: torch.export.Dim("batch", min=1)},), verbose=False, optimize=True,
        )
    buf = io.BytesIO()
    program.save(buf)
    return buf.getvalue()


def random_observations(trained: TrainedPolicy, n: int, seed: int) -> np.ndarray:
    """``n`` observations drawn around the normaliser's statistics, 3 std wide (normal).

    Far beyond that (e.g. normalised values of 500, actions of 35 that the env clips at 10)
    float32 rounding in a different summation order reaches 3e-5; nothing real is there."""
    rng = np.random.default_rng(seed)
    mean = trained.obs_mean.numpy().astype(np.float64)
    std = trained.obs_std.numpy().astype(np.float64)
    x = mean + 3.0 * std * rng.standard_normal((n, len(mean)))
    return x.astype(np.float32)


def recorded_observations(trained: TrainedPolicy, n: int, seed: int, envs: int = 16) -> np.ndarray:
    """``n`` observations recorded from HammerEnv driven by the torch policy (its action mapping)."""
    cfg = dataclasses.replace(env_config(trained.config), num_envs=envs, threads=1)
    env = HammerEnv(cfg, seed=seed)
    obs, out = env.reset(seed=seed), []
    while sum(len(o) for o in out) < n:
        out.append(obs.copy())
        obs, *_ = env.step(trained.act(obs))
    env.close()
    return np.concatenate(out)[:n]


def parity(model: bytes, trained: TrainedPolicy, obs: np.ndarray) -> tuple[float, float]:
    """``(max abs difference, max of difference / (PARITY_ATOL + PARITY_RTOL * |torch action|))``
    between onnxruntime and torch on ``obs`` (N, obs_dim): the two agree where the second is <= 1."""
    sess = session(model)
    got = np.concatenate([sess.run([OUTPUT], {INPUT: obs[i : i + 1000]})[0] for i in range(0, len(obs), 1000)])
    want = trained.act(obs).astype(np.float64)
    diff = np.abs(got.astype(np.float64) - want)
    return float(diff.max()), float((diff / (PARITY_ATOL + PARITY_RTOL * np.abs(want))).max())


def export(run_dir: str | Path, out: str | Path, n_random: int = 5000, n_recorded: int = 5000, seed: int = 0) -> dict:
    """Export ``run_dir``'s policy to ``out`` (.onnx) and its sidecar; returns the sidecar dict."""
    out = Path(out)
    if out.suffix != ".onnx":
        raise UserError("the output file must end in .onnx", f"--out {out}")
    if out.is_dir():
        raise UserError("is a folder, expected a file path", f"--out {out}")
    trained = load_trained(run_dir)
    trained_env = env_config(trained.config)
    if not speed_limited(trained_env):
        raise UserError(f"the policy was trained on the {trained_env.arm} arm, beyond the Gen3's limits; nothing written",
                        str(run_dir))
    if trained_env.task != "hammer":  # the sidecar, the safety layer and the sim robot know the table nail only
        raise UserError(f"the deploy loop strikes the table nail; this policy was trained at {trained_env.task}; "
                        "nothing written", str(run_dir))
    model = onnx_bytes(trained)
    obs = np.concatenate([random_observations(trained, n_random, seed), recorded_observations(trained, n_recorded, seed)])
    diff, ratio = parity(model, trained, obs)
    if not ratio <= 1.0:
        raise UserError(f"ONNX and torch policies differ by up to {diff:.3g}, {ratio:.3g}x the tolerance "
                        f"{PARITY_ATOL:g} + {PARITY_RTOL:g} * |action|; nothing written", str(run_dir))
    meta = sidecar_dict(trained, onnx_name=out.name, onnx_sha256=hashlib.sha256(model).hexdigest(),
                        parity={"observations": len(obs), "random": n_random, "recorded": n_recorded,
                                "max_abs_diff": diff, "atol": PARITY_ATOL, "rtol": PARITY_RTOL})
    write_bytes(out, model)
    write_json(sidecar_path(out), meta)  # last: a sidecar names the sha256 of the model it belongs to
    return meta
