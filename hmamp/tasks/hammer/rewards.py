"""The hammer task's reward, read in one place: the goal terms ``r_g`` (SPEC 3), each a small
function weighted in :class:`hmamp.sim.env_config.EnvConfig` (``w_force``, ``w_distance``,
``w_aim``), and how the style reward ``r_s`` is paid around the knock (``TrainConfig.style_payout``).

A knock ends the episode (``max_blows = 1``): :func:`rest_of_episode` pays the per-step terms for
the steps it forgoes, as if the head stayed on the nail, so a knock never costs the rewards it ends
(AMP's strike task pays the hit for the whole episode); :func:`knock_budget` makes a knock anywhere
inside the strike's time budget worth the same to a return discounted by ``reward_gamma``.
"""

from __future__ import annotations

import numpy as np
import torch

from hmamp.sim.env_config import EnvConfig


def rest_of_episode(cfg: EnvConfig, step: np.ndarray) -> np.ndarray:
    """``sum_{k=1}^{L - step} reward_gamma**k``: the discounted steps an episode that ends after
    ``step`` control steps (of its limit L) forgoes."""
    g, left = cfg.reward_gamma, np.maximum(cfg.episode_steps - np.asarray(step), 0)
    return g * (1.0 - g**left) / (1.0 - g) if g < 1.0 else left.astype(np.float64)


def knock_budget(cfg: EnvConfig, step: np.ndarray) -> np.ndarray:
    """``reward_gamma**-min(step, force_budget_steps)`` for a knock at episode ``step`` (0-based):
    1 without a budget."""
    return cfg.reward_gamma ** -np.minimum(np.asarray(step), cfg.force_budget_steps)


def force(cfg: EnvConfig, peak_force: np.ndarray, knock: np.ndarray, budget: np.ndarray) -> np.ndarray:
    """``w_force * min(F / F_d, 1)``, paid once per blow, in the step its force (N) first passes
    ``knock_force``, times the knock's budget."""
    return cfg.w_force * np.minimum(peak_force / cfg.force_scale, 1.0) * budget * knock


def distance(cfg: EnvConfig, head: np.ndarray, nail: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """``w_distance * (1 - tanh(d))``, ``d`` m from the hammer face to the nail head."""
    return cfg.w_distance * (1.0 - np.tanh(np.linalg.norm(head - nail, axis=1))) * (1.0 + rest)


def aim(cfg: EnvConfig, head: np.ndarray, nail: np.ndarray, rest: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """``w_aim * (1 - tanh(d_axis / aim_scale))``, ``d_axis`` m the face's distance from the nail's
    outward ``axis`` (3,) (for a table nail its horizontal distance): sharp where the distance term
    is flat, so the head held over the nail is paid for being there (a strike from there lands on
    the nail, not on the block)."""
    d = head - nail
    off_axis = np.linalg.norm(d - (d @ axis)[:, None] * axis, axis=1)
    return cfg.w_aim * (1.0 - np.tanh(off_axis / cfg.aim_scale)) * (1.0 + rest)


def goal_terms(cfg: EnvConfig, step: np.ndarray, peak_force: np.ndarray, knock: np.ndarray,
               ended_by_blows: np.ndarray, head: np.ndarray, nail: np.ndarray, diverged: np.ndarray,
               axis: np.ndarray):
    """The weighted goal terms of a step that ends at episode ``step`` (1 = the first), a diverged
    env paid 0; ``axis`` (3,) the nail's outward axis. Returns ``(terms {name: (N,) float32}, reward (N,) float64, knock budget, rest)``."""
    budget = knock_budget(cfg, step - 1)
    rest = rest_of_episode(cfg, step) * ended_by_blows
    terms = {
        "force": force(cfg, peak_force, knock, budget),
        "distance": distance(cfg, head, nail, rest),
        "aim": aim(cfg, head, nail, rest, axis),
    }
    reward = np.where(diverged, 0.0, sum(terms.values()))
    terms = {k: np.where(diverged, 0.0, v).astype(np.float32) for k, v in terms.items()}
    return terms, reward, budget, rest


def style_paid_each_step(payout: str, episode_step: np.ndarray, cfg: EnvConfig) -> torch.Tensor:
    """Which transitions (at ``episode_step``, (T, N)) are paid their own ``r_s``: all (``step``),
    those before the beat ``strike_after_steps`` (``beat``), none (``knock``)."""
    if payout == "knock":
        return torch.zeros(episode_step.shape)
    if payout == "beat":
        return torch.from_numpy(episode_step < cfg.strike_after_steps).float()
    return torch.ones(episode_step.shape)


def style_at_the_end(payout: str, info: dict, mean: torch.Tensor, beta: float, gamma: float,
                     cfg: EnvConfig) -> torch.Tensor:
    """What one step pays at the episode's mean style ``mean`` so far (N,): at a knock
    ``beta * mean * budget * sum_{k<L} gamma^k`` (``knock``: a held wind-up earns nothing, a more
    human-like swing makes the knock worth more), at an end by the blows ``beta * mean * rest``
    (``step`` and ``beat``: ending the episode with a knock costs no style reward)."""
    if payout == "knock":
        whole_episode = (1.0 - gamma**cfg.episode_steps) / (1.0 - gamma)
        budget = torch.from_numpy(np.asarray(info["knock_budget"])).float()
        return torch.from_numpy(info["knock"]) * beta * mean * budget * whole_episode
    return beta * mean * torch.from_numpy(np.asarray(info["rest"])).float()
