"""AMP + PPO training loop on :class:`hmamp.sim.env.HammerEnv`.

Per iteration (SPEC section 4):

1. collect ``num_steps_per_env`` control steps from every environment with the stochastic policy;
   for every step build the discriminator window (the last ``H`` feature frames + the frame of the
   state just reached), score it with the current discriminator (no grad) and mix
   ``r = scale * (alpha_g * r_g + beta_s * r_s)``;
2. discriminator updates on reference windows vs the replay buffer of recent policy windows;
3. the PPO update (rsl-rl-lib's ``PPO``, fed our mixed reward).

With ``style_weight = 0`` (RL-noAMP, or the style ablation) no discriminator is built and no
features are computed.
A run folder holds ``config.yaml``, ``checkpoint.pt`` (atomic), TensorBoard events,
``metrics.csv`` (the same scalars, one row per iteration) and, at the end, ``policy.pt``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import os
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict

from hmamp import config as config_io
from hmamp.errors import UserError
from hmamp.fileio import ensure_writable_dir, write_text
from hmamp.learn.amp import AMP
from hmamp.learn.checkpoint import layout_list, load_checkpoint, rng_state, save_checkpoint, set_rng_state
from hmamp.learn.config import TrainConfig, validate
from hmamp.learn.exploration import CorrelatedGaussianDistribution
from hmamp.learn.policy import export_policy
from hmamp.learn.reference_starts import motion_start_poses
from hmamp.learn.warm_start import BCAnchor, collect_demonstrations, warm_start
from hmamp.motion.clip import reference_clips
from hmamp.motion.dataset import MotionDataset
from hmamp.motion.features import FEATURE_DIM, amp_features
from hmamp.progress import bar
from hmamp.sim.env import HammerEnv

# Which amp_features columns the discriminator sees (hmamp.motion.features layout): "all";
# "tool": the tool axis and the head direction only ([6:9] and [11:14]), which the robot's wrist
# can match whatever its arm kinematics; "swing": those and the head's place relative to the
# nail ([14:17], m), so a hammer pushed straight down no longer looks like a human at rest;
# "head": the head's place only, its path: a person turns the hammer through ~140 degrees
# (pitch -20 to +120 in the published clips) in a third of a second, a turn the Gen3's wrist
# cannot make inside an episode, while the head's path it can follow.
AMP_FEATURE_SETS = {"all": list(range(FEATURE_DIM)), "tool": [6, 7, 8, 11, 12, 13],
                    "swing": [6, 7, 8, 11, 12, 13, 14, 15, 16], "head": [14, 15, 16]}

CONFIG_FILE = "config.yaml"
CHECKPOINT_FILE = "checkpoint.pt"
POLICY_FILE = "policy.pt"
METRICS_FILE = "metrics.csv"
OBS_GROUPS = {"actor": ["policy"], "critic": ["policy"]}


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


def mix_rewards(
    r_goal: torch.Tensor, r_style: torch.Tensor, goal_weight: float, style_weight: float, scale: float = 1.0
) -> torch.Tensor:
    """The reward PPO sees: ``scale * (goal_weight * r_goal + style_weight * r_style)``."""
    return scale * (goal_weight * r_goal + style_weight * r_style)


def resolve_device(name: str) -> str:
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise UserError("CUDA is not available on this machine", "device")
    return name


class AMPRunner:
    """Builds the environment, PPO and (if ``style_weight > 0``) the discriminator, and trains.

    Args:
        cfg: the full training config.
        out_dir: run folder (must exist when logging starts: :func:`start_run` makes it);
            ``None`` writes nothing (tests, benchmarks).
        progress: show a tqdm bar.
    """

    def __init__(self, cfg: TrainConfig, out_dir: str | Path | None = None, progress: bool = True) -> None:
        self.cfg = validate(cfg)
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.progress = progress
        self.device = resolve_device(cfg.device)
        self.torch_threads = cfg.torch_threads or min(os.cpu_count() or 1, 8)
        torch.set_num_threads(self.torch_threads)
        _seed_everything(cfg.seed)

        # the strike's time budget and the distance potential use exactly PPO's discount
        env_cfg = dataclasses.replace(cfg.env, reward_gamma=cfg.ppo.gamma)
        self.env = HammerEnv(env_cfg, seed=cfg.seed)
        if cfg.env.start_pose_fraction > 0:  # reference state initialisation from the clips
            self.env.set_start_poses(motion_start_poses(self.env.model, cfg.env, cfg.motions, cfg.amp.time_scale,
                                                       cfg.amp.upswing_height))
        self.obs_layout = tuple((str(n), int(s)) for n, s in self.env.obs_layout)
        self.num_envs = self.env.num_envs
        self.reward_scale = float(cfg.env.control_dt) if cfg.reward_dt_scale else 1.0
        obs = self._obs(self.env.reset())

        p = cfg.ppo
        dist = {"class_name": CorrelatedGaussianDistribution, "init_std": p.init_std,
                "std_range": (p.min_std, p.max_std), "correlation": p.noise_correlation}
        actor = MLPModel(obs, OBS_GROUPS, "actor", self.env.action_dim, p.actor_hidden_dims, p.activation,
                         p.obs_normalization, distribution_cfg=dist)
        critic = MLPModel(obs, OBS_GROUPS, "critic", 1, p.critic_hidden_dims, p.activation, p.obs_normalization)
        storage = RolloutStorage("rl", self.num_envs, cfg.num_steps_per_env, obs, [self.env.action_dim], self.device)
        self.alg = PPO(
            actor, critic, storage,
            num_learning_epochs=p.num_learning_epochs, num_mini_batches=p.num_mini_batches, clip_param=p.clip_param,
            gamma=p.gamma, lam=p.lam, value_loss_coef=p.value_loss_coef, entropy_coef=p.entropy_coef,
            learning_rate=p.learning_rate, max_grad_norm=p.max_grad_norm, use_clipped_value_loss=p.use_clipped_value_loss,
            schedule=p.schedule, desired_kl=p.desired_kl, device=self.device,
        )
        if p.critic_learning_rate > 0:
            self.alg.optimizer = torch.optim.Adam([{"params": actor.parameters(), "lr": p.learning_rate},
                                                   {"params": critic.parameters(), "lr": p.critic_learning_rate}])
        self.feature_index = AMP_FEATURE_SETS[cfg.amp.features]
        self.amp = self._build_amp() if cfg.style_weight > 0 else None
        self.obs = obs
        self.history: torch.Tensor | None = None  # (N, H + 1, F) last feature frames per env
        self._reset_history(np.ones(self.num_envs, bool))

        self.iteration = 0  # completed iterations
        self.total_steps = 0
        self.elapsed_s = 0.0  # training wall time over all sessions of this run
        self.last_rollout: dict[str, torch.Tensor] = {}
        self._ep_terms: dict[str, np.ndarray] = {}
        self._ep_len = np.zeros(self.num_envs, np.int64)
        self._style_sum = torch.zeros(self.num_envs)  # style reward so far in each episode
        self._style_count = torch.zeros(self.num_envs)
        self._demos: tuple[np.ndarray, np.ndarray, float] | None = None  # the warm start's, kept for the anchor
        self._bc_anchor: BCAnchor | None = None
        self._recent: deque[dict[str, float]] = deque(maxlen=max(100, self.num_envs))
        self._writer = None
        self._metrics: MetricsCSV | None = None

    # --- construction helpers -------------------------------------------------------------------

    def _build_amp(self) -> AMP:
        a = self.cfg.amp
        clips = reference_clips(self.cfg.motions, a.upswing_height)
        dt = float(self.cfg.env.control_dt) / a.time_scale  # clip time between two reference frames
        self.motion = MotionDataset(clips, dt=dt, history=a.history, device=self.device)

        def sample_reference(n: int, pad: torch.Tensor | None = None) -> torch.Tensor:
            return self.motion.sample(n, pad=pad)[..., self.feature_index]

        return AMP(
            a.history + 1, len(self.feature_index), sample_reference, a.hidden_dims, a.activation, a.normalize_inputs,
            a.learning_rate, a.weight_decay_trunk, a.weight_decay_head, a.grad_penalty, a.num_updates,
            a.batch_size, a.replay_size, a.gamma_d, self.device, a.pad_reference,
        )

    def _obs(self, obs: np.ndarray) -> TensorDict:
        t = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        return TensorDict({"policy": t}, batch_size=[t.shape[0]], device=self.device)

    def features(self, keypoints: np.ndarray, target: np.ndarray) -> torch.Tensor:
        """The discriminator's feature frame (N, F) of robot keypoints (N, 7, 3) m and nail heads (N, 3) m."""
        return torch.from_numpy(amp_features(keypoints, target)[..., self.feature_index]).to(self.device)

    def _reset_history(self, mask: np.ndarray) -> None:
        """Fill the windows of envs ``mask`` with their current (post-reset) frame, repeated."""
        if self.amp is None or not mask.any():
            return
        with torch.inference_mode():  # the history only ever lives in inference mode (rollouts)
            frame = self.features(self.env.keypoints()[mask], self.env.targets()[mask])
            window = fresh_windows(frame, self.cfg.amp.history)
            if self.history is None:
                self.history = window.clone()
            else:
                self.history[torch.from_numpy(mask).to(self.device)] = window

    # --- one iteration --------------------------------------------------------------------------

    def collect(self) -> dict[str, float]:
        """One rollout into PPO's storage, then the returns; per-step means and timings.

        The style reward of every step is computed after the rollout, in one batch with the same
        (unchanged) discriminator, and added to the stored rewards: the same numbers as scoring
        step by step, at a fraction of the cost of 24 small forward passes of a [1024, 512] MLP.
        """
        cfg, n, steps = self.cfg, self.num_envs, self.cfg.num_steps_per_env
        windows = None
        if self.amp is not None:
            windows = torch.zeros(steps, n, cfg.amp.history + 1, len(self.feature_index), device=self.device)
        self.alg.train_mode()
        # One torch thread while MuJoCo steps: idle OpenMP workers spinning between the small
        # per-step forward passes steal the cores from the physics threads (2-3x slower rollouts).
        torch.set_num_threads(1)
        try:
            with torch.inference_mode():
                goal, steps_info, env_s, episode_step = self._rollout(windows)
        finally:
            torch.set_num_threads(self.torch_threads)
        style = torch.zeros(steps, n)
        out = {"reward/goal": float(goal.mean()), "time/env_s": env_s}
        for name in steps_info[0][0].get("reward_terms", {}):
            out[f"reward/{name}"] = float(np.mean([info["reward_terms"][name] for info, _ in steps_info]))
        with torch.inference_mode():
            if windows is not None:
                flat = windows.reshape(steps * n, -1)
                r_s, d = self.amp.style_reward(flat)
                self.amp.record(flat, torch.from_numpy(episode_padding(episode_step, cfg.amp.history)).reshape(-1))
                style = raw_style = r_s.reshape(steps, n).cpu()
                if cfg.style_payout == "knock":  # paid at the knock by _adjust_knocks
                    style = torch.zeros_like(raw_style)
                elif cfg.style_steps > 0:
                    style = style * torch.from_numpy(episode_step < cfg.style_steps)
                r_s = style.reshape(-1).to(self.device)
                beta = self.style_weight_now()
                self.alg.storage.rewards += (self.reward_scale * beta * r_s).reshape(steps, n, 1)
                out.update({"reward/style": float(style.mean()), "amp/style_judged": float(raw_style.mean()),
                            "amp/D_policy_rollout": float(d.mean()), "amp/style_weight": beta})
                if cfg.knock_style_gate > 0 or cfg.knock_style_bonus or cfg.failure_style_bonus or cfg.style_payout == "knock":
                    out.update(self._adjust_knocks(raw_style, steps_info, episode_step, beta))
            self.alg.compute_returns(self.obs)
        for t, (info, done) in enumerate(steps_info):
            self._track_episodes(info, done, style[t].numpy())
        self.last_rollout = {"goal": goal, "style": style}
        return out

    def _adjust_knocks(self, r_s: torch.Tensor, steps_info: list[tuple[dict, np.ndarray]],
                       episode_step: np.ndarray, beta: float) -> dict[str, float]:
        """The knock terms that depend on the episode's mean style ``m`` (every step judged):
        ``knock_style_gate`` g scales the force reward by ``(1 - g) + g * m``;
        ``knock_style_bonus`` adds ``beta * m * sum_{k=1..R} gamma^k`` at a success, R = steps left
        (``failure_style_bonus``: at a failure);
        ``style_payout = "knock"`` adds ``beta * m * sum_{k=0..L-1} gamma^k`` at a success, L = the
        episode's step limit (the whole episode's style, paid at once), times the knock's time
        budget ``gamma^-min(t, env.force_budget_steps)`` as the force term: otherwise discounting
        the payout by the knock's step would cancel what a longer, more human-like swing earns."""
        cfg = self.cfg
        g, weight, gamma = cfg.knock_style_gate, self.goal_weight_now(), cfg.ppo.gamma
        factors = []
        for t, (info, done) in enumerate(steps_info):
            self._style_sum += r_s[t]
            self._style_count += 1
            mean = self._style_sum / self._style_count
            force = torch.as_tensor(info["reward_terms"]["force"], dtype=torch.float32)
            factor = (1.0 - g) + g * mean
            knocked = force > 0
            if g > 0 and knocked.any():
                factors.append(factor[knocked])
            extra = weight * force * (factor - 1.0)
            success = torch.from_numpy(info["success"])
            if cfg.knock_style_bonus or cfg.failure_style_bonus:
                left = torch.from_numpy(cfg.env.episode_steps - 1 - episode_step[t]).clamp(min=0).float()
                failure = torch.from_numpy(info["failure"])
                paid = success * cfg.knock_style_bonus + failure * cfg.failure_style_bonus
                extra = extra + paid * beta * mean * gamma * (1.0 - gamma**left) / (1.0 - gamma)
            if cfg.style_payout == "knock":
                budget = torch.from_numpy(gamma ** -np.minimum(episode_step[t], cfg.env.force_budget_steps)).float()
                extra = extra + success * beta * mean * budget * (1.0 - gamma**cfg.env.episode_steps) / (1.0 - gamma)
            self.alg.storage.rewards[t] += (self.reward_scale * extra).reshape(-1, 1).to(self.device)
            ended = torch.from_numpy(done)
            self._style_sum[ended] = 0.0
            self._style_count[ended] = 0.0
        return {"reward/knock_style_factor": float(torch.cat(factors).mean())} if factors else {}

    def demonstrations(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The clip tracker's demonstrations of this run (collected once, deterministic in the seed)."""
        if self._demos is None:
            self._demos = collect_demonstrations(self)
        return self._demos

    def anchor_learning_rate_now(self) -> float:
        """The anchor's learning rate this iteration: ``bc_anchor_learning_rate``, falling linearly to 0
        over ``bc_anchor_decay_iterations`` after the critic-first iterations; 0 without an anchor."""
        cfg = self.cfg
        if cfg.bc_anchor_steps == 0:
            return 0.0
        if cfg.bc_anchor_decay_iterations == 0:
            return cfg.bc_anchor_learning_rate
        start = cfg.bc_critic_iterations if cfg.bc_steps > 0 else 0
        left = 1.0 - (self.iteration - start) / cfg.bc_anchor_decay_iterations
        return cfg.bc_anchor_learning_rate * float(np.clip(left, 0.0, 1.0))

    def _in_stage2(self) -> bool:
        return self.cfg.stage2_start > 0 and self.iteration >= self.cfg.stage2_start

    def goal_weight_now(self) -> float:
        """alpha_g of this iteration: ``goal_weight``, or ``stage2_goal_weight`` from ``stage2_start``."""
        return self.cfg.stage2_goal_weight if self._in_stage2() else self.cfg.goal_weight

    def style_weight_now(self) -> float:
        """beta_s of this iteration: 0 until ``style_ramp_start``, then linear to ``style_weight``
        over ``style_ramp_iterations`` (the task is learned first; the style then reshapes it);
        ``stage2_style_weight`` from ``stage2_start``."""
        cfg = self.cfg
        if self._in_stage2():
            return cfg.stage2_style_weight
        if cfg.style_ramp_iterations <= 0:
            return cfg.style_weight if self.iteration >= cfg.style_ramp_start else 0.0
        frac = (self.iteration - cfg.style_ramp_start) / cfg.style_ramp_iterations
        return cfg.style_weight * float(np.clip(frac, 0.0, 1.0))

    def _rollout(self, windows: torch.Tensor | None) -> tuple[torch.Tensor, list[tuple[dict, np.ndarray]], float, np.ndarray]:
        """Step all envs ``num_steps_per_env`` times, storing transitions with the goal part of the reward.

        Fills ``windows[t]`` (N, H + 1, F) with each transition's discriminator window when given.
        Returns the goal rewards (T, N), each step's ``(info, done)``, the seconds spent in
        ``env.step`` and each transition's step index in its episode (T, N).
        """
        cfg, steps = self.cfg, self.cfg.num_steps_per_env
        goal = torch.zeros(steps, self.num_envs)
        steps_info: list[tuple[dict, np.ndarray]] = []
        episode_step = np.zeros((steps, self.num_envs), np.int64)
        env_s = 0.0
        for t in range(steps):
            episode_step[t] = self.env.episode_step
            actions = self.alg.act(self.obs)
            t0 = time.perf_counter()
            obs, r_goal, terminated, truncated, info = self.env.step(actions.cpu().numpy())
            env_s += time.perf_counter() - t0
            done = np.logical_or(terminated, truncated)
            goal[t] = torch.as_tensor(r_goal, dtype=torch.float32)
            if windows is not None:
                # the window of this transition: the previous H frames + the (pre-reset) frame reached
                frame = self.features(info["keypoints"], info["target"])
                windows[t] = advance_windows(self.history, frame)
                self.history = windows[t].clone()
                self._reset_history(done)
            # the goal part now; collect() adds the style part once the whole rollout is scored
            reward = mix_rewards(goal[t], torch.zeros_like(goal[t]), self.goal_weight_now(), 0.0, self.reward_scale)
            self.obs = self._obs(obs)
            time_outs = torch.as_tensor(np.logical_and(truncated, ~terminated) & cfg.ppo.bootstrap_timeouts, device=self.device)
            self.alg.process_env_step(self.obs, reward.to(self.device), torch.as_tensor(done, device=self.device),
                                      {"time_outs": time_outs})
            steps_info.append((info, done))
        return goal, steps_info, env_s, episode_step

    def _track_episodes(self, info: dict, done: np.ndarray, r_style: np.ndarray) -> None:
        terms = dict(info.get("reward_terms", {}))
        if self.amp is not None:
            terms["style"] = r_style
        for name, value in terms.items():
            acc = self._ep_terms.setdefault(name, np.zeros(self.num_envs))
            acc += np.asarray(value, dtype=np.float64)
        self._ep_len += 1
        for i in np.flatnonzero(done):
            ep = {f"episode/{k}": float(v[i]) for k, v in self._ep_terms.items()}
            ep["episode/length"] = float(self._ep_len[i])
            ep["episode/success"] = float(bool(info.get("success", np.zeros(self.num_envs, bool))[i]))
            if "failure" in info:
                ep["episode/failure"] = float(bool(info["failure"][i]))
            for kind, hit in info.get("failure_contacts", {}).items():
                ep[f"episode/failure_{kind}"] = float(bool(hit[i]))
            self._recent.append(ep)
            for v in self._ep_terms.values():
                v[i] = 0.0
            self._ep_len[i] = 0

    def update(self) -> dict[str, float]:
        """Discriminator updates, then the PPO update; losses and timings."""
        out: dict[str, float] = {}
        t0 = time.perf_counter()
        if self.amp is not None:
            out.update({f"amp/{k}": v for k, v in self.amp.update().items()})
        t1 = time.perf_counter()
        # After a warm start the critic first learns the cloned policy's values: PPO's first steps on
        # a random critic's advantages undo the clone (measured: knocks 1.00 -> 0.16 in one update).
        frozen = self.cfg.bc_steps > 0 and self.iteration < self.cfg.bc_critic_iterations
        self.alg.actor.requires_grad_(not frozen)
        try:
            losses = self.alg.update()
        finally:
            self.alg.actor.requires_grad_(True)
        anchor_rate = self.anchor_learning_rate_now()
        if anchor_rate > 0 and not frozen:
            if self._bc_anchor is None:
                obs, actions, _ = self.demonstrations()
                self._bc_anchor = BCAnchor(self.alg.actor, obs, actions, self.cfg.bc_anchor_steps,
                                           anchor_rate, seed=self.cfg.seed)
            out["bc/anchor_loss"] = self._bc_anchor.step(anchor_rate)
            out["bc/anchor_learning_rate"] = anchor_rate
        t2 = time.perf_counter()
        out.update({f"ppo/{k}": float(v) for k, v in losses.items()})
        out["ppo/learning_rate"] = float(self.alg.learning_rate)
        out["ppo/action_std"] = float(self.alg.actor.distribution.std_param.detach().clamp(
            self.cfg.ppo.min_std, self.cfg.ppo.max_std).mean())
        out["time/disc_s"] = t1 - t0
        out["time/ppo_s"] = t2 - t1
        return out

    def step(self) -> dict[str, float]:
        """One full iteration; returns its scalars (also logged when a run folder is set)."""
        t0 = time.perf_counter()
        warm = warm_start(self) if self.iteration == 0 and self.cfg.bc_steps > 0 else {}
        stats = self.collect()
        stats.update(warm)
        t1 = time.perf_counter()
        stats.update(self.update())
        dt = time.perf_counter() - t0
        steps = self.num_envs * self.cfg.num_steps_per_env
        self.iteration += 1
        self.total_steps += steps
        self.elapsed_s += dt
        stats["time/collect_s"] = t1 - t0
        stats["time/iteration_s"] = dt
        stats["perf/steps_per_s"] = steps / dt
        stats["perf/env_steps_per_s"] = steps / max(stats["time/env_s"], 1e-9)
        if self._recent:
            keys = sorted({k for ep in self._recent for k in ep})
            for k in keys:
                vals = [ep[k] for ep in self._recent if k in ep]
                stats[k] = float(np.mean(vals))
        stats.update({"iteration": self.iteration, "env_steps": self.total_steps, "wall_s": self.elapsed_s})
        return stats

    # --- the loop -------------------------------------------------------------------------------

    def learn(self) -> dict[str, float]:
        """Train until ``cfg.num_iterations``; checkpoints every ``save_interval`` and at the end."""
        last: dict[str, float] = {}
        pbar = bar(self.cfg.num_iterations, "train", "it", disable=not self.progress)
        pbar.update(self.iteration)
        try:
            while self.iteration < self.cfg.num_iterations:
                last = self.step()
                self.log(last)
                if self.iteration % self.cfg.save_interval == 0 or self.iteration == self.cfg.num_iterations:
                    self.save()
                pbar.update(1)
                post = {"steps/s": f"{last['perf/steps_per_s']:.0f}"}
                if "episode/success" in last:
                    post["success"] = f"{last['episode/success']:.2f}"
                if "reward/style" in last:
                    post["style"] = f"{last['reward/style']:.3f}"
                pbar.set_postfix(post, refresh=False)
        finally:
            pbar.close()
            if self._writer is not None:
                self._writer.flush()
        if self.out_dir is not None:
            self.export(self.out_dir / POLICY_FILE)
        return last

    def log(self, stats: dict[str, float]) -> None:
        """Write one iteration's scalars to TensorBoard and metrics.csv (nothing without a run folder)."""
        if self.out_dir is None:
            return
        if self._writer is None:
            from torch.utils.tensorboard import SummaryWriter

            # purge_step drops events a killed session wrote after the checkpoint it resumed from.
            self._writer = SummaryWriter(log_dir=str(self.out_dir), purge_step=self.iteration)
        for k, v in stats.items():
            if k not in ("iteration",) and isinstance(v, (int, float)) and math.isfinite(v):
                self._writer.add_scalar(k, v, self.iteration)
        if self._metrics is None:
            self._metrics = MetricsCSV(self.out_dir / METRICS_FILE, keep_until=self.iteration - 1)
        self._metrics.append(stats)

    # --- checkpoints and export -----------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        state = {
            "iteration": self.iteration,
            "total_steps": self.total_steps,
            "elapsed_s": self.elapsed_s,
            "obs_layout": layout_list(self.obs_layout),
            "config": config_io.to_dict(self.cfg),
            "ppo": self.alg.save(),
            "learning_rate": float(self.alg.learning_rate),
            "amp": self.amp.state_dict() if self.amp is not None else None,
            "rng": rng_state(),
        }
        env_rng = getattr(self.env, "rng", None)
        if isinstance(env_rng, np.random.Generator):
            state["env_rng"] = env_rng.bit_generator.state
        return state

    def load_state_dict(self, state: dict[str, Any], where: str = "checkpoint") -> None:
        if (state.get("amp") is None) != (self.amp is None):
            raise UserError("checkpoint and config disagree on the style reward (style_weight 0 vs > 0)", where)
        try:
            self.alg.load(state["ppo"], None, strict=True)
            if self.amp is not None:
                self.amp.load_state_dict(state["amp"])
        except (KeyError, RuntimeError, ValueError) as e:
            raise UserError(f"checkpoint does not fit this config: {str(e).splitlines()[0][:160]}", where) from None
        self.alg.learning_rate = float(state["learning_rate"])
        self.iteration = int(state["iteration"])
        self.total_steps = int(state["total_steps"])
        self.elapsed_s = float(state["elapsed_s"])
        set_rng_state(state["rng"])
        env_rng = getattr(self.env, "rng", None)
        if isinstance(env_rng, np.random.Generator) and "env_rng" in state:
            env_rng.bit_generator.state = state["env_rng"]

    def save(self, path: str | Path | None = None) -> Path | None:
        """Write the checkpoint atomically (default: ``<run>/checkpoint.pt``)."""
        if path is None:
            if self.out_dir is None:
                return None
            path = self.out_dir / CHECKPOINT_FILE
        save_checkpoint(path, self.state_dict())
        return Path(path)

    def load(self, path: str | Path) -> None:
        """Restore a checkpoint of this config's layout (refuses another observation layout)."""
        self.load_state_dict(load_checkpoint(path, self.obs_layout), str(path))
        # Fresh episodes after a restore: the simulator state is not part of a checkpoint.
        self.obs = self._obs(self.env.reset())
        self._reset_history(np.ones(self.num_envs, bool))
        self._ep_len[:] = 0
        self._style_sum.zero_()
        self._style_count.zero_()
        for v in self._ep_terms.values():
            v[:] = 0.0

    def export(self, path: str | Path) -> None:
        """Write the deterministic policy (``policy.pt``) for evaluation, demos and the robot."""
        actor = self.alg.get_policy()
        norm = actor.obs_normalizer
        if self.cfg.ppo.obs_normalization:
            mean, std, eps = norm.mean, norm.std, float(norm.eps)
        else:
            dim = sum(s for _, s in self.obs_layout)
            mean, std, eps = torch.zeros(dim), torch.ones(dim), 0.0
        export_policy(path, actor.mlp, mean, std, eps, self.obs_layout, list(self.cfg.ppo.actor_hidden_dims),
                      self.cfg.ppo.activation, self.env.action_dim, config_io.to_dict(self.cfg))


# --- run folders ---------------------------------------------------------------------------------


def start_run(cfg: TrainConfig, out_dir: str | Path, progress: bool = True) -> AMPRunner:
    """A new run in ``out_dir`` (refuses a folder that already holds a run: use ``--resume``)."""
    out = Path(out_dir)
    if (out / CONFIG_FILE).exists() or (out / CHECKPOINT_FILE).exists():
        raise UserError("run folder already holds a run; use --resume or another --out", str(out))
    runner = AMPRunner(cfg, out, progress)  # bad options fail here, before the folder is made
    ensure_writable_dir(out)
    config_io.save(cfg, out / CONFIG_FILE)
    return runner


def resume_run(out_dir: str | Path, num_iterations: int | None = None, progress: bool = True) -> AMPRunner:
    """Continue the run in ``out_dir`` from its last checkpoint (or from scratch if none was written)."""
    out = Path(out_dir)
    for stray in out.glob(f".{CHECKPOINT_FILE}.*.tmp"):  # a checkpoint write cut by a kill
        stray.unlink()
    cfg = load_config(out / CONFIG_FILE)
    if num_iterations is not None:
        cfg.num_iterations = num_iterations
        config_io.save(cfg, out / CONFIG_FILE)
    runner = AMPRunner(cfg, out, progress)
    if (out / CHECKPOINT_FILE).exists():
        runner.load(out / CHECKPOINT_FILE)
    MetricsCSV(out / METRICS_FILE, keep_until=runner.iteration)  # drop rows logged after the checkpoint
    return runner


def load_config(path: Path) -> TrainConfig:
    try:
        return config_io.load(TrainConfig, path)
    except TypeError as e:  # a required field is missing from the file
        raise UserError(f"incomplete config: {e}", str(path)) from None


class MetricsCSV:
    """``metrics.csv``: one row of scalars per iteration, for plots without TensorBoard.

    Rows are appended; when a row brings new columns (episode statistics appear once the first
    episodes end) the file is rewritten atomically with the wider header. Opening it keeps only
    the rows of iterations ``<= keep_until`` (a killed session may have logged past its checkpoint;
    a line cut by the kill is dropped).
    """

    def __init__(self, path: Path, keep_until: int) -> None:
        self.path = path
        self.rows: list[dict[str, str]] = []
        self.columns: list[str] = []
        if path.exists():
            with open(path, newline="") as f:
                reader = csv.DictReader(f)
                self.columns = list(reader.fieldnames or [])
                for row in reader:
                    try:
                        it = int(float(row.get("iteration") or "nan"))
                    except ValueError:
                        continue
                    if it <= keep_until and None not in row.values():
                        self.rows.append(row)
            self._rewrite()

    def append(self, stats: dict[str, float]) -> None:
        row = {k: repr(float(v)) if isinstance(v, float) else str(v) for k, v in stats.items()}
        self.rows.append(row)
        new = [k for k in row if k not in self.columns]
        if new or not self.path.exists():
            self.columns = (["iteration"] if "iteration" not in self.columns else []) + self.columns
            self.columns += [k for k in new if k not in self.columns]
            self._rewrite()
        else:
            with open(self.path, "a", newline="") as f:
                csv.DictWriter(f, self.columns, restval="").writerow(row)

    def _rewrite(self) -> None:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, self.columns, restval="")
        writer.writeheader()
        writer.writerows(self.rows)
        write_text(self.path, buf.getvalue())


def _seed_everything(seed: int) -> None:
    import random

    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
