"""Exploration noise correlated in time, for PPO's Gaussian policy.

White noise, drawn anew every 20 ms control step, averages out before the arm has moved: a
policy that holds a pose almost never tries a long, consistent move away from it (such as the
down-stroke from a held wind-up). Noise that follows an AR(1) process keeps each step's marginal
distribution the policy's Gaussian ``N(mean, std)`` but lets a deviation last several steps
(correlated action noise in PPO: Hollenstein et al., 2022). PPO still scores each action by the
Gaussian's log-probability, so the update is the usual one.
"""

from __future__ import annotations

import math

import torch
from rsl_rl.modules import GaussianDistribution


class CorrelatedGaussianDistribution(GaussianDistribution):
    """rsl-rl's Gaussian with AR(1) noise: ``e_t = rho e_{t-1} + sqrt(1 - rho^2) w_t``, ``w_t ~ N(0, 1)``,
    action ``= mean + std * e_t``. ``correlation`` rho in [0, 1); 0 is white noise. The noise's
    correlation time is ``-dt / ln(rho)`` (0.19 s for rho = 0.9 at 50 Hz)."""

    def __init__(self, output_dim: int, correlation: float = 0.0, **kwargs) -> None:
        super().__init__(output_dim, **kwargs)
        if not 0.0 <= correlation < 1.0:
            raise ValueError(f"correlation must be in [0, 1), got {correlation}")
        self.correlation = float(correlation)
        self._noise: torch.Tensor | None = None

    @torch.no_grad()  # as torch's Normal.sample: actions carry no graph
    def sample(self) -> torch.Tensor:
        rho = self.correlation
        if rho == 0.0:
            return super().sample()  # exactly rsl-rl's draw (and random stream)
        mean, std = self._distribution.mean, self._distribution.stddev
        white = torch.randn_like(mean)
        if self._noise is not None and self._noise.shape == white.shape:
            self._noise = rho * self._noise + math.sqrt(1.0 - rho * rho) * white
        else:  # the first draw (or a batch of another size) starts from the stationary N(0, 1)
            self._noise = white
        return mean + std * self._noise
