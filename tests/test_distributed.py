"""Training across processes (hmamp.learn.distributed): two CPU processes on gloo.

One spawn of two ranks checks, in order: (b) one PPO update and one discriminator step of two
ranks, each on half of a fixed batch, equal one process's on the whole batch (gradients,
parameters, normalisers); the cloning anchor's averaged step leaves the actor the same on both
ranks; (a) after a short training run and its resume, the actor, critic and discriminator are
identical on the two ranks while their envs differ; (c) only rank 0 wrote the run folder.
"""

from __future__ import annotations

import copy
import json
import os
import socket
import time
from pathlib import Path

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from tensordict import TensorDict

from hmamp import config as config_io
from hmamp.errors import UserError
from hmamp.learn import distributed
from hmamp.learn.amp import AMP
from hmamp.learn.config import AMPConfig
from hmamp.learn.checkpoint import load_checkpoint
from hmamp.learn.cloning import BCAnchor
from hmamp.learn.ppo import HammerPPO
from hmamp.learn.presets import preset
from hmamp.learn.train import make_runner, resume_run, start_run

WORLD = 2
STEPS, ENVS, OBS, ACT = 6, 8, 10, 6  # the fixed rollout: ENVS // WORLD envs per rank
WINDOW, FEATURES, DISC_BATCH = 3, 4, 32  # the fixed discriminator batch: DISC_BATCH // WORLD per rank
TOLERANCE = dict(rtol=1e-4, atol=1e-6)
TINY = ["num_steps_per_env=4", "ppo.num_learning_epochs=1", "ppo.num_mini_batches=2", "amp.batch_size=64",
        "amp.num_updates=1", "amp.replay_size=2000", "torch_threads=1", "env.threads=1", "env.num_envs=4",
        "style_weight=0.4", "save_interval=2", "num_iterations=2"]
TORCHRUN_VARS = ("WORLD_SIZE", "RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# --- (b): the fixed batch, whole vs split ----------------------------------------------------------

def fixed_rollout() -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return {"obs": torch.randn(STEPS + 1, ENVS, OBS, generator=g), "actions": 0.3 * torch.randn(STEPS, ENVS, ACT, generator=g),
            "rewards": torch.randn(STEPS, ENVS, generator=g), "dones": torch.rand(STEPS, ENVS, generator=g) < 0.15}


def td(x: torch.Tensor) -> TensorDict:
    return TensorDict({"policy": x}, batch_size=[x.shape[0]])


def ppo_update(envs: slice, ranks: distributed.Ranks) -> HammerPPO:
    """A fresh PPO after one update (one epoch, one mini-batch) on ``envs`` of the fixed rollout."""
    p = copy.deepcopy(preset("quick").ppo)
    p.num_learning_epochs, p.num_mini_batches = 1, 1
    p.actor_hidden_dims = p.critic_hidden_dims = (32, 16)
    data = {k: v[:, envs] for k, v in fixed_rollout().items()}
    n = data["obs"].shape[1]
    torch.manual_seed(3)
    alg = HammerPPO(p, td(data["obs"][0]), ACT, n, STEPS, "cpu", ranks)
    with torch.inference_mode():
        for t in range(STEPS):
            alg.act(td(data["obs"][t]))  # values and the distribution of obs[t]; the action is the fixed one
            alg.transition.actions = data["actions"][t]
            alg.transition.actions_log_prob = alg.actor.get_output_log_prob(data["actions"][t])
            alg.process_env_step(td(data["obs"][t + 1]), data["rewards"][t], data["dones"][t], {})
        alg.compute_returns(td(data["obs"][STEPS]))
    alg.update()
    return alg


def disc_reference(n: int, pad: torch.Tensor | None = None) -> torch.Tensor:
    return torch.randn(n, WINDOW, FEATURES)


def disc_step(rows: slice, ranks: distributed.Ranks, start: dict | None) -> tuple[AMP, dict]:
    """A discriminator from the state ``start`` (or fresh) after one step on ``rows`` of the fixed batch."""
    torch.manual_seed(4)
    amp = AMP(WINDOW, FEATURES, disc_reference, AMPConfig(hidden_dims=(32, 16), grad_penalty=10.0), ranks=ranks)
    if start is not None:
        amp.disc.load_state_dict(start)
    start = copy.deepcopy(amp.disc.state_dict())
    g = torch.Generator().manual_seed(1)
    ref, pol = (torch.randn(DISC_BATCH, WINDOW * FEATURES, generator=g) for _ in range(2))
    amp.train_step(ref[rows], pol[rows])
    return amp, start


def grads(*modules: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {f"{i}.{k}": p.grad.clone() for i, m in enumerate(modules) for k, p in m.named_parameters() if p.grad is not None}


def states(*modules: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {f"{i}.{k}": v.clone() for i, m in enumerate(modules) for k, v in m.state_dict().items()}


def max_difference(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> float:
    assert a.keys() == b.keys() and a
    for k in a:
        torch.testing.assert_close(a[k].double(), b[k].double(), **TOLERANCE, msg=lambda m, k=k: f"{k}: {m}")
    return max(float((a[k].double() - b[k].double()).abs().max()) for k in a)


# --- the ranks -------------------------------------------------------------------------------------

def rank_main(rank: int, port: int, tmp: str) -> None:
    os.environ.update(WORLD_SIZE=str(WORLD), RANK=str(rank), LOCAL_RANK=str(rank), MASTER_ADDR="127.0.0.1",
                      MASTER_PORT=str(port))
    torch.set_num_threads(1)
    whole, half = slice(None), slice(rank * ENVS // WORLD, (rank + 1) * ENVS // WORLD)
    rows = slice(rank * DISC_BATCH // WORLD, (rank + 1) * DISC_BATCH // WORLD)
    # one process on the whole batch, before the process group exists
    single = ppo_update(whole, distributed.SINGLE)
    single_disc, start = disc_step(whole, distributed.SINGLE, None)

    ranks, device = distributed.setup("cpu")
    assert dist.is_initialized() and ranks == distributed.Ranks(rank, rank, WORLD) and device == "cpu"
    assert dist.get_backend() == "gloo"
    split = ppo_update(half, ranks)
    split_disc, _ = disc_step(rows, ranks, start)
    figures = {
        "ppo_grad_max_abs_diff": max_difference(grads(single.actor, single.critic), grads(split.actor, split.critic)),
        "ppo_state_max_abs_diff": max_difference(states(single.actor, single.critic), states(split.actor, split.critic)),
        "disc_grad_max_abs_diff": max_difference(grads(single_disc.disc), grads(split_disc.disc)),
        "disc_state_max_abs_diff": max_difference(states(single_disc.disc), states(split_disc.disc)),
    }
    # the anchor: each rank its own batches, one averaged step
    g = torch.Generator().manual_seed(5)
    x, y = torch.randn(64, OBS, generator=g).numpy(), torch.randn(64, ACT, generator=g).numpy()
    BCAnchor(split.actor, x, y, steps=2, learning_rate=1e-3, batch_size=16, seed=rank, ranks=ranks).step()
    actors = distributed.gather(states(split.actor), ranks)
    assert all(torch.equal(actors[0][k], actors[1][k]) for k in actors[0])

    # (a) and (c): a short run, then its resume, the same folder on both ranks
    run = Path(tmp) / "run"
    cfg = config_io.override(preset("quick"), TINY)
    runner = start_run(cfg, run, progress=False)
    assert (runner.out_dir is None) == (rank > 0) and runner.ranks == ranks
    runner.learn()
    check_same_networks(runner, ranks)
    runner = resume_run(run, num_iterations=3, progress=False)
    assert runner.iteration == 2
    runner.learn()
    check_same_networks(runner, ranks)
    assert runner.total_steps == 3 * 4 * 4 * WORLD
    if rank == 0:
        (Path(tmp) / "figures.json").write_text(json.dumps(figures))
    distributed.close()


def check_same_networks(runner, ranks: distributed.Ranks) -> None:
    nets = distributed.gather(states(runner.alg.actor, runner.alg.critic, runner.style.amp.disc), ranks)
    different = [k for k in nets[0] if not torch.equal(nets[0][k], nets[1][k])]
    assert not different, different
    obs = distributed.gather(runner.alg.storage.observations["policy"].clone(), ranks)
    assert not torch.equal(obs[0], obs[1]), "both ranks stepped the same envs (seed + rank)"


# --- the tests -------------------------------------------------------------------------------------

def test_two_ranks_average_to_one_process(tmp_path):
    if not (dist.is_available() and dist.is_gloo_available()):
        pytest.skip("torch.distributed with the gloo backend is not available in this torch build")
    context = mp.start_processes(rank_main, args=(free_port(), str(tmp_path)), nprocs=WORLD, join=False,
                                 start_method="spawn")
    deadline = time.monotonic() + 240
    while not context.join(timeout=5):
        if time.monotonic() > deadline:
            for p in context.processes:
                p.terminate()
            pytest.fail("the two ranks did not finish in 240 s")
    figures = json.loads((tmp_path / "figures.json").read_text())
    print("two ranks on half the batch vs one process on all of it:", figures)

    run = tmp_path / "run"
    rows = (run / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 3  # a header, iterations 1..3: one writer
    assert len(list(run.glob("events.out.tfevents.*"))) == 2  # rank 0's, per session
    assert {p.name for p in run.iterdir() if not p.name.startswith("events")} == \
        {"config.yaml", "checkpoint.pt", "metrics.csv", "policy.pt"}
    state = load_checkpoint(run / "checkpoint.pt")
    assert state["iteration"] == 3 and len(state["rank_rng"]) == WORLD
    assert not torch.equal(state["rank_rng"][0]["rng"]["torch"], state["rank_rng"][1]["rng"]["torch"])


def test_no_torchrun_variables_no_process_group(monkeypatch):
    for name in TORCHRUN_VARS:
        monkeypatch.delenv(name, raising=False)
    assert distributed.setup("cpu") == (distributed.SINGLE, "cpu")
    cfg = config_io.override(preset("quick"), TINY + ["num_iterations=1"])
    runner = make_runner(cfg, progress=False)
    runner.step()
    assert runner.ranks == distributed.SINGLE and runner.alg.is_multi_gpu is False
    assert not (dist.is_available() and dist.is_initialized())
    assert distributed.from_env({"WORLD_SIZE": "1", "RANK": "0"}) == distributed.SINGLE


@pytest.mark.parametrize("environ", [{"WORLD_SIZE": "two"}, {"WORLD_SIZE": "2", "RANK": "2"},
                                     {"WORLD_SIZE": "2", "RANK": "0", "LOCAL_RANK": "-1"}])
def test_bad_torchrun_variables_are_user_errors(environ):
    with pytest.raises(UserError, match="environment"):
        distributed.from_env(environ)
