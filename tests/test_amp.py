"""AMP discriminator, loss, style reward, replay buffer; checkpoint and exported-policy files."""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch
from rsl_rl.modules import MLP

from hmamp.errors import UserError
from hmamp.learn.amp import AMP, Discriminator, PolicyReplayBuffer, disc_loss, style_reward
from hmamp.learn.config import AMPConfig
from hmamp.learn.checkpoint import check_layout, load_checkpoint, rng_state, save_checkpoint, set_rng_state
from hmamp.learn.policy import export_policy, load_policy

DIM = 12


def toy_reference(n: int, pad: torch.Tensor | None = None) -> torch.Tensor:
    """Reference 'windows' (n, 3, 4): a cluster around +1 (no episode starts to pad)."""
    return (1.0 + 0.1 * torch.randn(n, 3, 4))


def test_style_reward_bounds_and_value_at_one():
    d = torch.linspace(-10.0, 10.0, 1001)
    r = style_reward(d)
    assert float(r.min()) == 0.0 and float(r.max()) <= 1.0
    assert float(style_reward(torch.tensor(1.0))) == 1.0
    assert float(style_reward(torch.tensor(-1.0))) == 0.0  # the policy target of the LSGAN gives 0
    assert float(style_reward(torch.tensor(0.0))) == pytest.approx(0.75)
    assert torch.all(r[d > 3.0] == 0.0) and torch.all(r[d < -1.0] == 0.0)


def test_disc_loss_decreases_on_separable_data():
    torch.manual_seed(0)
    amp = AMP(3, 4, toy_reference, AMPConfig(hidden_dims=(64, 32), learning_rate=1e-3, num_updates=1, batch_size=128,
                                             replay_size=1000, grad_penalty=1.0))
    amp.record(-1.0 + 0.1 * torch.randn(1000, 3, 4))  # policy cluster around -1
    first = amp.update()
    for _ in range(60):
        last = amp.update()
    assert last["disc_loss"] < 0.5 * first["disc_loss"]
    assert last["D_ref"] > 0.5 and last["D_policy"] < -0.5
    r_ref, _ = amp.style_reward(toy_reference(256))
    r_pol, _ = amp.style_reward(-1.0 + 0.1 * torch.randn(256, 3, 4))
    assert float(r_ref.mean()) > float(r_pol.mean()) + 0.3


def test_gradient_penalty_matches_finite_differences():
    torch.manual_seed(1)
    disc = Discriminator(DIM, (32, 16)).double()
    disc.update_normalization(torch.randn(500, DIM).double() * 3.0 + 2.0)  # non-trivial normaliser
    ref = torch.randn(5, DIM).double()
    pol = torch.randn(5, DIM).double()
    terms = disc_loss(disc, ref, pol, w_gp=1.0)
    # Finite differences of D with respect to the normalised input, sample by sample.
    x = disc.normalized(ref).detach()
    h = 1e-6
    gp_fd = 0.0
    for i in range(x.shape[0]):
        g = torch.zeros(DIM, dtype=torch.float64)
        for j in range(DIM):
            e = torch.zeros(DIM, dtype=torch.float64)
            e[j] = h
            g[j] = (disc.score(x[i : i + 1] + e) - disc.score(x[i : i + 1] - e)).item() / (2 * h)
        gp_fd += float(g.square().sum())
    gp_fd /= x.shape[0]
    assert float(terms.grad_penalty) == pytest.approx(gp_fd, rel=1e-5)
    expected = float(terms.ref + terms.policy) + 0.5 * 1.0 * gp_fd
    assert float(terms.total.detach()) == pytest.approx(expected, rel=1e-6)
    # w_gp scales only the penalty term.
    t10 = disc_loss(disc, ref, pol, w_gp=10.0)
    assert float(t10.total.detach() - t10.ref - t10.policy) == pytest.approx(5.0 * gp_fd, rel=1e-5)


def test_normaliser_shared_by_reference_and_policy():
    torch.manual_seed(2)
    amp = AMP(3, 4, toy_reference, AMPConfig(hidden_dims=(16, 8), num_updates=1, batch_size=256, replay_size=500))
    mean_ref_only = amp.disc.normalizer.mean.mean().item()
    assert mean_ref_only == pytest.approx(1.0, abs=0.05)
    amp.record(-1.0 + 0.1 * torch.randn(500, 3, 4))
    for _ in range(20):
        amp.update()
    assert abs(amp.disc.normalizer.mean.mean().item()) < 0.5  # pulled toward the policy cluster too


def test_replay_buffer_keeps_most_recent():
    buf = PolicyReplayBuffer(5, 2)
    buf.insert(torch.arange(6.0).reshape(3, 2))
    assert buf.size == 3
    buf.insert(torch.arange(6.0, 14.0).reshape(4, 2))
    assert buf.size == 5
    kept = sorted(buf.data[:, 0].tolist())
    assert kept == [4.0, 6.0, 8.0, 10.0, 12.0]  # the oldest two windows were overwritten
    buf.insert(torch.arange(100.0, 120.0).reshape(10, 2))
    assert sorted(buf.data[:, 0].tolist()) == [110.0, 112.0, 114.0, 116.0, 118.0]
    assert buf.sample(50).shape == (50, 2)


def test_amp_state_round_trip(tmp_path):
    torch.manual_seed(3)
    a = AMP(3, 4, toy_reference, AMPConfig(hidden_dims=(16, 8), num_updates=2, batch_size=32, replay_size=100))
    a.record(torch.randn(50, 3, 4))
    a.update()
    save_checkpoint(tmp_path / "c.pt", {"amp": a.state_dict(), "obs_layout": [["q", 7]]})
    b = AMP(3, 4, toy_reference, AMPConfig(hidden_dims=(16, 8)))
    b.load_state_dict(load_checkpoint(tmp_path / "c.pt")["amp"])
    x = torch.randn(10, 3, 4)
    assert torch.equal(a.style_reward(x)[1], b.style_reward(x)[1])


def test_checkpoint_refuses_other_layout_and_garbage(tmp_path):
    path = tmp_path / "c.pt"
    save_checkpoint(path, {"obs_layout": [["joint_pos", 7], ["joint_vel", 7]], "iteration": 3})
    assert load_checkpoint(path, (("joint_pos", 7), ("joint_vel", 7)))["iteration"] == 3
    with pytest.raises(UserError) as e:
        load_checkpoint(path, (("joint_pos", 7), ("joint_vel", 7), ("prev_action", 7)))
    assert "layout" in e.value.line() and "\n" not in e.value.line()
    with pytest.raises(UserError):
        check_layout([["a", 3]], [["b", 3]], "x")
    (tmp_path / "bad.pt").write_bytes(b"not a torch file")
    with pytest.raises(UserError):
        load_checkpoint(tmp_path / "bad.pt")
    with pytest.raises(UserError):
        load_checkpoint(tmp_path / "missing.pt")


def test_rng_state_round_trip(tmp_path):
    save_checkpoint(tmp_path / "r.pt", {"rng": rng_state(), "obs_layout": []})
    a = (torch.rand(3), np.random.rand(3), random.random())
    set_rng_state(load_checkpoint(tmp_path / "r.pt")["rng"])
    b = (torch.rand(3), np.random.rand(3), random.random())
    assert torch.equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]


def test_exported_policy_acts_and_checks_layout(tmp_path):
    torch.manual_seed(4)
    layout = (("joint_pos", 7), ("nail_pos", 3))
    mlp = MLP(10, 7, [512, 256, 128], "elu")
    mean, std = torch.randn(10), torch.rand(10) + 0.5
    export_policy(tmp_path / "policy.pt", mlp, mean, std, 1e-2, layout, [512, 256, 128], "elu", 7, {"seed": 1})
    policy = load_policy(tmp_path / "policy.pt", obs_layout=layout)
    obs = np.random.default_rng(0).normal(size=(5, 10)).astype(np.float32)
    want = mlp((torch.from_numpy(obs) - mean) / (std + 1e-2)).detach().numpy()
    got = policy.act(obs)
    assert got.shape == (5, 7) and got.dtype == np.float32
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    assert policy.act(obs[0]).shape == (7,)
    assert policy.obs_layout == layout and policy.config == {"seed": 1}
    with pytest.raises(UserError):
        load_policy(tmp_path / "policy.pt", obs_layout=(("joint_pos", 7), ("nail_pos", 2)))
    with pytest.raises(UserError):
        policy.act(np.zeros((2, 9), np.float32))


def test_replay_buffer_keeps_padding_with_windows():
    buf = PolicyReplayBuffer(4, 2)
    buf.insert(torch.arange(6.0).reshape(3, 2), torch.tensor([3, 2, 1]))
    buf.insert(torch.arange(6.0, 10.0).reshape(2, 2))  # no pad given: 0
    x, pad = buf.sample(200, return_pad=True)
    expected = {6.0: 0, 2.0: 2, 4.0: 1, 8.0: 0}  # window 0 (pad 3) was overwritten
    assert {float(a): int(b) for a, b in zip(x[:, 0], pad)} == expected


def test_pad_reference_pads_the_reference_batch_as_the_policy_batch():
    seen = []

    def reference(n, pad=None):
        seen.append(pad)
        return toy_reference(n)

    amp = AMP(3, 4, reference, AMPConfig(hidden_dims=(16, 8), num_updates=1, batch_size=64, replay_size=100))  # pads by default
    amp.record(torch.randn(100, 3, 4), torch.full((100,), 2))
    amp.update()
    assert seen[-1] is not None and torch.equal(seen[-1], torch.full((64,), 2))
    plain = AMP(3, 4, lambda n: toy_reference(n),
                AMPConfig(hidden_dims=(16, 8), num_updates=1, batch_size=64, replay_size=100, pad_reference=False))
    plain.record(torch.randn(100, 3, 4))
    plain.update()  # a one-argument reference sampler still works without pad_reference


def test_max_margin_holds_the_discriminator_short_of_saturation():
    def train(max_margin: float) -> list[dict]:
        torch.manual_seed(0)
        amp = AMP(3, 4, toy_reference, AMPConfig(hidden_dims=(64, 32), learning_rate=1e-3, num_updates=1, batch_size=128,
                                                 replay_size=1000, grad_penalty=1.0, max_margin=max_margin))
        amp.record(-1.0 + 0.1 * torch.randn(1000, 3, 4))
        return [amp.update() for _ in range(80)]

    free, held = train(0.0), train(1.0)
    assert all(s["stepped"] == 1.0 for s in free)
    assert free[-1]["D_ref"] - free[-1]["D_policy"] > 1.5
    skipped = [s for s in held if s["stepped"] == 0.0]
    assert skipped and all(s["D_ref"] - s["D_policy"] > 1.0 for s in skipped)
    assert held[-1]["D_ref"] - held[-1]["D_policy"] < 1.3  # one step past the margin at most
