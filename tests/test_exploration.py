"""Correlated exploration noise: the policy's Gaussian at every step, correlated across steps."""

import numpy as np
import pytest
import torch

from hmamp.learn.exploration import CorrelatedGaussianDistribution


def _draws(rho: float, steps: int = 4000, envs: int = 64) -> np.ndarray:
    torch.manual_seed(0)
    dist = CorrelatedGaussianDistribution(2, correlation=rho, init_std=0.5)
    mean = torch.tensor([[0.3, -1.0]]).repeat(envs, 1)
    out = []
    for _ in range(steps):
        dist.update(mean)
        out.append(dist.sample().numpy())
    return np.stack(out)  # (steps, envs, 2)


@pytest.mark.parametrize("rho", [0.0, 0.9])
def test_each_step_is_the_policy_gaussian_and_successive_steps_correlate_by_rho(rho):
    a = _draws(rho)
    np.testing.assert_allclose(a.mean(axis=(0, 1)), [0.3, -1.0], atol=0.02)
    np.testing.assert_allclose(a.std(axis=(0, 1)), [0.5, 0.5], rtol=0.03)
    e = a - a.mean(axis=(0, 1))
    lag1 = (e[1:] * e[:-1]).mean() / (e * e).mean()
    assert abs(lag1 - rho) < 0.02


def test_correlation_outside_the_unit_interval_is_refused():
    with pytest.raises(ValueError, match="correlation"):
        CorrelatedGaussianDistribution(2, correlation=1.0)


def test_no_correlation_is_rsl_rls_gaussian_draw_for_draw():
    from rsl_rl.modules import GaussianDistribution

    mean = torch.randn(8, 3)
    draws = []
    for dist in (CorrelatedGaussianDistribution(3, correlation=0.0, init_std=0.7), GaussianDistribution(3, init_std=0.7)):
        torch.manual_seed(3)
        dist.update(mean)
        draws.append(torch.stack([dist.sample() for _ in range(5)]))
    torch.testing.assert_close(draws[0], draws[1], rtol=0, atol=0)
