"""The style reward: discriminator windows of the rollout, their AMP scores, and how they are paid.

One object owns everything the human motion prior adds to a run: each env's history of feature
frames (the window of the transition just taken), the discriminator (:class:`hmamp.learn.amp.AMP`,
trained on the reference clips), and the payout. It *returns* the style part of the reward for a
whole rollout; the runner adds it to PPO's stored rewards in one place.

How the style is paid (``TrainConfig.style_payout``: ``step``, SPEC 3; ``beat``; ``knock``) is the
task's rule, read with the rest of its reward (``env.rewards``, e.g.
:mod:`hmamp.tasks.hammer.rewards`): which steps are paid their own ``r_s``
(``style_paid_each_step``) and what an episode's end pays at its mean ``r_s`` so far
(``style_at_the_end``).
"""

from __future__ import annotations

import numpy as np
import torch

from hmamp.learn import distributed
from hmamp.learn.amp import AMP
from hmamp.learn.config import AMP_FEATURE_SETS, TrainConfig
from hmamp.motion.dataset import MotionDataset
from hmamp.motion.features import amp_features


def fresh_windows(frame: torch.Tensor, history: int) -> torch.Tensor:
    """Discriminator windows (N, H + 1, F) of episodes that start at ``frame`` (N, F): it, repeated."""
    return frame[:, None, :].expand(-1, history + 1, -1)


def advance_windows(windows: torch.Tensor, frame: torch.Tensor) -> torch.Tensor:
    """The windows (N, H + 1, F) one step on: the oldest frame dropped, ``frame`` (N, F) appended."""
    return torch.cat([windows[:, 1:], frame[:, None, :]], dim=1)


def episode_padding(episode_step: np.ndarray, history: int) -> np.ndarray:
    """How many leading frames of a transition's window are its episode's first frame repeated
    (see :func:`fresh_windows`), from the episode step the transition starts at (0 = first)."""
    return np.maximum(history - 1 - np.asarray(episode_step), 0)


class StyleReward:
    """The AMP style reward of a run with ``style_weight > 0``.

    Args:
        cfg: the run's config (``motion``, ``amp``, ``style_weight``, ``style_payout``, ``ppo.gamma``).
        clips: the loaded reference clips (:func:`hmamp.motion.clip.reference_clips`).
        num_envs: environments.  device: torch device of the discriminator.
        ranks: the training processes (:mod:`hmamp.learn.distributed`).
        task_rewards: the task's reward module (the env's ``rewards``): its style payout rule.
        target_axis: (3,) the nail's outward axis (the env's ``target_axis``): the robot's
            features are taken in the strike frame it spans (:func:`hmamp.motion.features.strike_plane_rotation`).
    """

    def __init__(self, cfg: TrainConfig, clips: list, num_envs: int, device: str = "cpu",
                 ranks: distributed.Ranks = distributed.SINGLE, task_rewards=None, target_axis=None) -> None:
        self.cfg, self.num_envs, self.device = cfg, num_envs, device
        self.task_rewards, self.target_axis = task_rewards, target_axis
        m, a = cfg.motion, cfg.amp
        self.history_len = m.history
        self.feature_index = AMP_FEATURE_SETS[m.features]
        dt = float(cfg.env.control_dt) / m.time_scale  # clip time between two reference frames
        self.motion = MotionDataset(clips, dt=dt, history=m.history, device=device)
        self.amp = AMP(m.history + 1, len(self.feature_index), self.sample_reference, a, device, ranks)
        self.history: torch.Tensor | None = None  # (N, H + 1, F): each env's last frames
        self.windows: torch.Tensor | None = None  # (T, N, H + 1, F): this rollout's transitions
        self._style_sum = torch.zeros(num_envs)  # r_s so far in each episode (the end payouts)
        self._style_count = torch.zeros(num_envs)

    def sample_reference(self, n: int, pad: torch.Tensor | None = None) -> torch.Tensor:
        """``n`` reference windows (n, H + 1, F) of the clips (padded as ``pad``, see AMP)."""
        return self.motion.sample(n, pad=pad)[..., self.feature_index]

    def features(self, keypoints: np.ndarray, target: np.ndarray) -> torch.Tensor:
        """The discriminator's feature frame (N, F) of robot keypoints (N, 7, 3) m and nail heads (N, 3) m."""
        return torch.from_numpy(amp_features(keypoints, target, self.target_axis)[..., self.feature_index]).to(self.device)

    # --- during the rollout ---------------------------------------------------------------------

    def reset(self, mask: np.ndarray, keypoints: np.ndarray, targets: np.ndarray) -> None:
        """Start the windows of envs ``mask`` afresh at their (post-reset) keypoints and targets (N, ...)."""
        if not mask.any():
            return
        with torch.inference_mode():  # the history only ever lives in inference mode (rollouts)
            window = fresh_windows(self.features(keypoints[mask], targets[mask]), self.history_len)
            if self.history is None:
                self.history = window.clone()
            else:
                self.history[torch.from_numpy(mask).to(self.device)] = window

    def begin_rollout(self, steps: int) -> None:
        self.windows = torch.zeros(steps, self.num_envs, self.history_len + 1, len(self.feature_index),
                                   device=self.device)

    def observe(self, t: int, info: dict, done: np.ndarray, env) -> None:
        """Record transition ``t``'s window: the last H frames + the (pre-reset) frame reached
        (``info`` of ``env.step``); envs ``done`` start afresh at ``env``'s post-reset state."""
        self.windows[t] = advance_windows(self.history, self.features(info["keypoints"], info["target"]))
        self.history = self.windows[t].clone()
        if done.any():
            self.reset(done, env.keypoints(), env.targets())

    # --- after the rollout ----------------------------------------------------------------------

    def rewards(self, steps_info: list[tuple[dict, np.ndarray]], episode_step: np.ndarray,
                scale: float) -> tuple[torch.Tensor, torch.Tensor, dict[str, float]]:
        """Score the rollout's windows once, store them for the discriminator, and pay them.

        Args:
            steps_info: each step's ``(info, done)``.  episode_step: (T, N) each transition's step
                in its episode.  scale: the reward scale (the control period, or 1).
        Returns:
            ``(reward (T, N, 1) to add to PPO's, per-step style paid (T, N), statistics)``.
        """
        cfg, (steps, n) = self.cfg, episode_step.shape
        flat = self.windows.reshape(steps * n, -1)
        r_s, d = self.amp.style_reward(flat)
        self.amp.record(flat, torch.from_numpy(episode_padding(episode_step, self.history_len)).reshape(-1))
        judged = r_s.reshape(steps, n).cpu()
        paid = judged * self.task_rewards.style_paid_each_step(cfg.style_payout, episode_step, cfg.env)
        beta = cfg.style_weight
        reward = (scale * beta * paid.reshape(-1).to(self.device)).reshape(steps, n, 1)
        reward = reward + scale * self._end_payouts(judged, steps_info, beta).unsqueeze(-1).to(self.device)
        stats = {"reward/style": float(paid.mean()), "amp/style_judged": float(judged.mean()),
                 "amp/D_policy_rollout": float(d.mean()), "amp/style_weight": beta}
        return reward, paid, stats

    def _end_payouts(self, r_s: torch.Tensor, steps_info: list[tuple[dict, np.ndarray]], beta: float) -> torch.Tensor:
        """(T, N): what each step pays at its episode's mean style so far (the task's
        ``style_at_the_end``)."""
        out = torch.zeros_like(r_s)
        for t, (info, done) in enumerate(steps_info):
            self._style_sum += r_s[t]
            self._style_count += 1
            mean = self._style_sum / self._style_count
            out[t] = self.task_rewards.style_at_the_end(self.cfg.style_payout, info, mean, beta, self.cfg.ppo.gamma, self.cfg.env)
            ended = torch.from_numpy(done)
            self._style_sum[ended] = 0.0
            self._style_count[ended] = 0.0
        return out

    def restart(self) -> None:
        """Forget the episodes in flight (after a checkpoint restore: the envs start afresh)."""
        self._style_sum.zero_()
        self._style_count.zero_()

    def update(self) -> dict[str, float]:
        """The discriminator's updates of this iteration; its loss terms and mean D."""
        return {f"amp/{k}": v for k, v in self.amp.update().items()}

    def state_dict(self) -> dict:
        return self.amp.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.amp.load_state_dict(state)
