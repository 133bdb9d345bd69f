"""The training loop: collect -> update -> log -> save, the rsl_rl way.

Per iteration (SPEC 4):

1. collect ``num_steps_per_env`` control steps from every env with the stochastic policy; the env
   pays the goal terms (:mod:`hmamp.tasks.hammer.env`), PPO stores ``scale * goal_weight * r_g``; then the
   style reward of the whole rollout, scored at once by the current discriminator
   (:class:`hmamp.learn.style.StyleReward`), is added to the stored rewards, and the returns made;
2. the discriminator's updates on reference windows vs recent policy windows;
3. the PPO update (:class:`hmamp.learn.ppo.HammerPPO`), then the cloning anchor if the recipe has one.

The runner is handed a built env and the loaded clips (:func:`hmamp.learn.train.make_runner`
builds both from a config). With ``style_weight = 0`` there is no discriminator at all.

Across processes (``ranks``, :mod:`hmamp.learn.distributed`) every rank runs this loop on its
own envs; the updates average the gradients, the logged scalars are the ranks' means, and only
rank 0 writes the run folder (checkpoints, which hold every rank's random streams, metrics, the
policy).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from tensordict import TensorDict

from hmamp import config as config_io
from hmamp.errors import UserError
from hmamp.learn import cloning, distributed
from hmamp.learn.checkpoint import layout_list, load_checkpoint, rng_state, save_checkpoint, set_rng_state
from hmamp.learn.config import TrainConfig
from hmamp.learn.logger import EpisodeStats, RunLogger
from hmamp.learn.policy import export_policy
from hmamp.learn.ppo import HammerPPO
from hmamp.learn.style import StyleReward
from hmamp.progress import bar
from hmamp.tasks.hammer.env import HammerEnv

CHECKPOINT_FILE = "checkpoint.pt"
POLICY_FILE = "policy.pt"


class AMPRunner:
    """PPO with the style reward (if ``cfg.style_weight > 0``) and the cloning accelerator (if
    ``cfg.bc.steps`` or ``cfg.bc.anchor_steps``), on ``env``.

    Args:
        cfg: the run's (validated) config.  env: the environments (``cfg.env``).
        clips: the loaded reference clips.  device: torch device of the networks.
        out_dir: run folder for logs and checkpoints; ``None`` writes nothing.
        progress: show a progress bar in :meth:`learn`.
        ranks: the training processes; ``out_dir`` and ``progress`` count on rank 0 only.
    """

    def __init__(self, cfg: TrainConfig, env: HammerEnv, clips: list, device: str = "cpu",
                 out_dir: str | Path | None = None, progress: bool = True,
                 ranks: distributed.Ranks = distributed.SINGLE) -> None:
        self.cfg, self.env, self.clips, self.device, self.ranks = cfg, env, clips, device, ranks
        self.out_dir = Path(out_dir) if out_dir is not None and ranks.is_main else None
        self.progress = progress and ranks.is_main
        self.num_envs = env.num_envs
        self.obs_layout = tuple((str(n), int(s)) for n, s in env.obs_layout)
        self.reward_scale = float(cfg.env.control_dt) if cfg.reward_dt_scale else 1.0
        self.obs = self._obs(env.reset())
        style_share = cfg.ppo.style_share if cfg.style_weight > 0 else 0.0
        self.alg = HammerPPO(cfg.ppo, self.obs, env.action_dim, self.num_envs, cfg.num_steps_per_env, device, ranks,
                             style_share)
        if cfg.init_from:
            self._init_from(cfg.init_from)
        self.style = StyleReward(cfg, clips, self.num_envs, device, ranks, env.rewards, env.target_axis) if cfg.style_weight > 0 else None
        self.broadcast()
        if self.style is not None:
            self.style.reset(np.ones(self.num_envs, bool), env.keypoints(), env.targets())
        self.episodes = EpisodeStats(self.num_envs)
        self.iteration = 0  # completed iterations
        self.total_steps = 0
        self.elapsed_s = 0.0  # training wall time over all sessions of this run
        self.last_rollout: dict[str, torch.Tensor] = {}
        self._demos: cloning.Demonstrations | None = None
        self._anchor: cloning.BCAnchor | None = None
        self._logger: RunLogger | None = None
        self._torch_threads = torch.get_num_threads()

    def broadcast(self) -> None:
        """Rank 0's actor, critic and discriminator (with their normalisers) to every rank."""
        if self.ranks.enabled:
            self.alg.broadcast_parameters()
            distributed.broadcast([self.style.amp.disc] if self.style is not None else [], self.ranks)

    def _init_from(self, path: str) -> None:
        """Start the actor and critic from the checkpoint at ``path`` (same observation layout)."""
        state = load_checkpoint(path, self.obs_layout)
        try:
            self.alg.load(state["ppo"], {"actor": True, "critic": True}, strict=True)
        except (KeyError, RuntimeError) as e:
            raise UserError(f"its networks do not fit this config: {str(e).splitlines()[0][:160]}", path) from None

    def _obs(self, obs: np.ndarray) -> TensorDict:
        t = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        return TensorDict({"policy": t}, batch_size=[t.shape[0]], device=self.device)

    def demonstrations(self) -> cloning.Demonstrations:
        """The clip tracker's demonstrations of this run (collected once, deterministic in the seed)."""
        if self._demos is None:
            c = self.cfg
            self._demos = cloning.collect_demonstrations(self.env.cfg, self.clips, c.motion.time_scale, c.bc,
                                                         c.seed + 1, c.ppo.noise_correlation)
        return self._demos

    # --- one iteration --------------------------------------------------------------------------

    def collect(self) -> dict[str, float]:
        """One rollout into PPO's storage (goal and style rewards), then the returns; its means."""
        steps, n = self.cfg.num_steps_per_env, self.num_envs
        goal = torch.zeros(steps, n)
        steps_info: list[tuple[dict, np.ndarray]] = []
        episode_step = np.zeros((steps, n), np.int64)
        env_s = 0.0
        if self.style is not None:
            self.style.begin_rollout(steps)
        self.alg.train_mode()
        # One torch thread while MuJoCo steps: idle OpenMP workers spinning between the small
        # per-step forward passes steal the cores from the physics threads (2-3x slower rollouts).
        torch.set_num_threads(1)
        try:
            with torch.inference_mode():
                for t in range(steps):
                    episode_step[t] = self.env.episode_step
                    actions = self.alg.act(self.obs)
                    t0 = time.perf_counter()
                    obs, r_goal, terminated, truncated, info = self.env.step(actions.cpu().numpy())
                    env_s += time.perf_counter() - t0
                    done = np.logical_or(terminated, truncated)
                    goal[t] = torch.as_tensor(r_goal, dtype=torch.float32)
                    if self.style is not None:
                        self.style.observe(t, info, done, self.env)
                    self.obs = self._obs(obs)
                    reward = self.reward_scale * (self.cfg.goal_weight * goal[t])  # the style part comes below
                    # No bootstrapping at a time-out (nor at a diverged env): the time is observed and
                    # a knock after the limit counts for nothing, so the limit is part of the task;
                    # a bootstrapped time-out would pay gamma * V for running out the clock.
                    self.alg.process_env_step(self.obs, reward.to(self.device), torch.as_tensor(done, device=self.device),
                                              {})
                    steps_info.append((info, done))
        finally:
            torch.set_num_threads(self._torch_threads)
        out = {"reward/goal": float(goal.mean()), "time/env_s": env_s}
        for name in steps_info[0][0].get("reward_terms", {}):
            out[f"reward/{name}"] = float(np.mean([info["reward_terms"][name] for info, _ in steps_info]))
        style = torch.zeros(steps, n)
        with torch.inference_mode():
            if self.style is not None:
                reward, style, stats = self.style.rewards(steps_info, episode_step, self.reward_scale)
                self.alg.add_style_rewards(reward)  # the one place the style reward reaches PPO
                out.update(stats)
            self.alg.compute_returns(self.obs)
        out.update(self.alg.advantage_stats)
        for t, (info, done) in enumerate(steps_info):
            self.episodes.add(info, done, style[t].numpy() if self.style is not None else None)
        self.last_rollout = {"goal": goal, "style": style}
        return out

    def update(self) -> dict[str, float]:
        """Discriminator updates, the PPO update and the cloning anchor; losses and timings."""
        bc = self.cfg.bc
        t0 = time.perf_counter()
        out = self.style.update() if self.style is not None else {}
        t1 = time.perf_counter()
        frozen = bc.steps > 0 and self.iteration < bc.critic_iterations
        losses = self.alg.update(freeze_actor=frozen)
        if bc.anchor_steps > 0 and not frozen:
            if self._anchor is None:
                demos = self.demonstrations()
                self._anchor = cloning.BCAnchor(self.alg.actor, demos.obs, demos.actions, bc.anchor_steps,
                                                bc.anchor_learning_rate, seed=self.cfg.seed + self.ranks.rank,
                                                ranks=self.ranks)
            out["bc/anchor_loss"] = self._anchor.step(bc.anchor_learning_rate)
            out["bc/anchor_learning_rate"] = bc.anchor_learning_rate
        t2 = time.perf_counter()
        out.update({f"ppo/{k}": float(v) for k, v in losses.items()})
        out["ppo/learning_rate"] = float(self.alg.learning_rate)
        out["ppo/action_std"] = float(self.alg.actor.distribution.std_param.detach().clamp(
            self.cfg.ppo.min_std, self.cfg.ppo.max_std).mean())
        out["time/disc_s"] = t1 - t0
        out["time/ppo_s"] = t2 - t1
        return out

    def step(self) -> dict[str, float]:
        """One full iteration; returns its scalars."""
        t0 = time.perf_counter()
        warm = {}
        if self.iteration == 0 and self.cfg.bc.steps > 0:
            warm = cloning.warm_start(self.alg.actor, self.demonstrations(), self.cfg.bc, self.cfg.seed)
            self.broadcast()  # the same clone on every rank already, unless a GPU's sums differ
        stats = self.collect()
        stats.update(warm)
        t1 = time.perf_counter()
        stats.update(self.update())
        dt = time.perf_counter() - t0
        steps = self.num_envs * self.cfg.num_steps_per_env
        self.iteration += 1
        self.total_steps += steps * self.ranks.world_size
        self.elapsed_s += dt
        stats.update({"time/collect_s": t1 - t0, "time/iteration_s": dt, "perf/steps_per_s": steps / dt,
                      "perf/env_steps_per_s": steps / max(stats["time/env_s"], 1e-9)})
        stats.update(self.episodes.means())
        stats = distributed.mean_stats(stats, self.ranks)
        stats.update({"iteration": self.iteration, "env_steps": self.total_steps, "wall_s": self.elapsed_s})
        return stats

    # --- the loop -------------------------------------------------------------------------------

    def learn(self, after_iteration: Callable[[AMPRunner], dict | None] | None = None) -> dict[str, float]:
        """Train until ``cfg.num_iterations``; checkpoints every ``save_interval`` and at the end;
        ``after_iteration(self)`` after each iteration is logged (``hmamp.eval.looks``); what it
        returns (a dict or None) joins the progress line."""
        last: dict[str, float] = {}
        pbar = bar(self.cfg.num_iterations, "train", "it", disable=not self.progress)
        pbar.update(self.iteration)
        try:
            while self.iteration < self.cfg.num_iterations:
                last = self.step()
                self.log(last)
                extra = after_iteration(self) if after_iteration is not None else None
                if self.iteration % self.cfg.save_interval == 0 or self.iteration == self.cfg.num_iterations:
                    self.save()
                pbar.update(1)
                post = {"steps/s": f"{last['perf/steps_per_s']:.0f}"}
                for key, label in (("episode/success", "success"), ("reward/style", "style")):
                    if key in last:
                        post[label] = f"{last[key]:.3f}"
                post.update(extra or {})
                pbar.set_postfix(post, refresh=False)
        finally:
            pbar.close()
            if self._logger is not None:
                self._logger.close()
        if self.out_dir is not None:
            self.export(self.out_dir / POLICY_FILE)
        return last

    def log(self, stats: dict[str, float]) -> None:
        """Write one iteration's scalars to TensorBoard and metrics.csv (nothing without a run folder)."""
        if self.out_dir is None:
            return
        if self._logger is None:
            self._logger = RunLogger(self.out_dir, start=self.iteration)
        self._logger.log(stats, self.iteration)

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
            "amp": self.style.state_dict() if self.style is not None else None,
            "rng": rng_state(),
            "env_rng": self.env.rng.bit_generator.state,
        }
        if self.ranks.enabled:  # every rank's streams ("rng" stays rank 0's)
            state["rank_rng"] = distributed.gather({"rng": state["rng"], "env_rng": state["env_rng"]}, self.ranks)
        return state

    def load_state_dict(self, state: dict[str, Any], where: str = "checkpoint") -> None:
        if (state.get("amp") is None) != (self.style is None):
            raise UserError("checkpoint and config disagree on the style reward (style_weight 0 vs > 0)", where)
        try:
            self.alg.load(state["ppo"], None, strict=True)
            if self.style is not None:
                self.style.load_state_dict(state["amp"])
        except (KeyError, RuntimeError, ValueError) as e:
            raise UserError(f"checkpoint does not fit this config: {str(e).splitlines()[0][:160]}", where) from None
        self.alg.learning_rate = float(state["learning_rate"])
        self.iteration = int(state["iteration"])
        self.total_steps = int(state["total_steps"])
        self.elapsed_s = float(state["elapsed_s"])
        streams = state.get("rank_rng")
        if self.ranks.enabled and streams is not None and len(streams) == self.ranks.world_size:
            mine = streams[self.ranks.rank]
        elif self.ranks.is_main:
            mine = state
        else:  # saved by another number of processes: this rank keeps its fresh seed + rank streams
            mine = {}
        if "rng" in mine:
            set_rng_state(mine["rng"])
        if "env_rng" in mine:
            self.env.rng.bit_generator.state = mine["env_rng"]

    def save(self, path: str | Path | None = None) -> Path | None:
        """Write the checkpoint atomically (default: ``<run>/checkpoint.pt``); across processes
        every rank calls it (their random streams are gathered) and rank 0 writes."""
        if path is None and self.out_dir is None and not self.ranks.enabled:
            return None
        state = self.state_dict()
        if not self.ranks.is_main:
            return None
        if path is None:
            if self.out_dir is None:
                return None
            path = self.out_dir / CHECKPOINT_FILE
        save_checkpoint(path, state)
        return Path(path)

    def load(self, path: str | Path) -> None:
        """Restore a checkpoint of this config's layout (refuses another observation layout)."""
        self.load_state_dict(load_checkpoint(path, self.obs_layout), str(path))
        # Fresh episodes after a restore: the simulator state is not part of a checkpoint.
        self.obs = self._obs(self.env.reset())
        if self.style is not None:
            self.style.reset(np.ones(self.num_envs, bool), self.env.keypoints(), self.env.targets())
            self.style.restart()
        self.episodes.restart()

    def export(self, path: str | Path) -> None:
        """Write the deterministic policy (``policy.pt``) for evaluation, demos and the robot."""
        actor = self.alg.get_policy()
        if self.cfg.ppo.obs_normalization:
            norm = actor.obs_normalizer
            mean, std, eps = norm.mean, norm.std, float(norm.eps)
        else:
            dim = sum(s for _, s in self.obs_layout)
            mean, std, eps = torch.zeros(dim), torch.ones(dim), 0.0
        export_policy(path, actor.mlp, mean, std, eps, self.obs_layout, list(self.cfg.ppo.actor_hidden_dims),
                      self.cfg.ppo.activation, self.env.action_dim, config_io.to_dict(self.cfg))
