"""Behaviour cloning of the clips: an opt-in accelerator beyond the paper's method (``TrainConfig.bc``).

The actor first imitates the reference clips, tracked in the sim (the warm start), and an anchor
keeps fitting it to them during PPO. Both take an actor and :class:`Demonstrations`, nothing else.

PPO alone does not find the human swing in minutes: the straight strike is found first, and a
rise of 25 consistent steps away from the nail before the strike is too rare a draw of the
exploration noise for the style reward to pull the policy onto it. So before the first
iteration the arm tracks the reference clips' hammer-head paths (relative to each episode's
nail, slowed down as the discriminator's reference, ``motion.time_scale``) with a Cartesian
velocity controller, and the actor is fitted to those actions; ``BCAnchor`` keeps fitting it
to them during PPO (measured: with no anchor HMAMP and its style-0 ablation both lost the
swing within 10 minutes; with a weak one the style reward keeps it and the ablation drops it).
The RL-noAMP baseline skips it (:func:`hmamp.learn.config.rl_noamp`).

Cartesian actions only (``env.action_mode = "cartesian"``): the tracker commands the head's
velocity, which is exactly that action.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict

from hmamp.learn import distributed
from hmamp.learn.config import CloningConfig
from hmamp.motion.dataset import clip_features
from hmamp.motion.features import HEAD, HEAD_POSITION, PIVOT, strike_plane_rotation
from hmamp.sim.env_config import EnvConfig
from hmamp.tasks.hammer.env import HammerEnv


class ClipTracker:
    """Cartesian actions that make the hammer head follow a reference clip's path to the nail.

    Each episode draws one clip. The paths are in the strike-plane frame of
    :func:`hmamp.motion.features.strike_plane_rotation` (x from the arm's pivot toward the nail),
    as the features and the Frechet distance are; they are turned into each episode's world
    frame. The head's command at episode step ``t`` is the clip's velocity
    at frame ``t`` plus ``gain * (path(t) - head)``; the start's offset from the clip's first frame
    fades out over ``fade_steps``; past the clip's last frame the head goes on at the clip's final
    speed straight at the nail. The hammer's orientation is held (angular velocity 0).

    Args:
        paths: per clip, ``(L, 3)`` head minus target, m, one frame per control step.
        num_envs: episodes tracked at once.  control_dt: s.  gain: 1/s.  fade_steps: control steps.
    """

    def __init__(self, paths: list[np.ndarray], num_envs: int, control_dt: float, gain: float = 5.0,
                 fade_steps: int = 20) -> None:
        self.lengths = np.array([len(p) for p in paths])
        longest = int(self.lengths.max())
        self.paths = np.stack([np.concatenate([p, np.repeat(p[-1:], longest - len(p), 0)]) for p in paths])
        self.velocity = np.diff(self.paths, axis=1, append=self.paths[:, -1:]) / control_dt
        last = self.paths[np.arange(len(paths)), self.lengths - 1] - self.paths[np.arange(len(paths)), self.lengths - 2]
        self.final_speed = np.linalg.norm(last, axis=1) / control_dt  # m/s
        self.gain, self.fade_steps = float(gain), max(int(fade_steps), 1)
        self.clip = np.zeros(num_envs, np.int64)  # each env's clip this episode
        self.offset = np.zeros((num_envs, 3))  # m, its start's head offset from the clip's first frame
        self.rotation = np.tile(np.eye(3), (num_envs, 1, 1))  # world -> each env's strike plane

    def start(self, env: HammerEnv, mask: np.ndarray, rng: np.random.Generator) -> None:
        """Draw a clip for the episodes of ``mask`` that start now, and note their start offsets."""
        self.clip[mask] = rng.integers(len(self.lengths), size=int(mask.sum()))
        kp, target = env.keypoints()[mask], env.targets()[mask]
        self.rotation[mask] = strike_plane_rotation(kp[:, PIVOT], target)  # the paths' frame, per env
        head_to_target = np.einsum("nij,nj->ni", self.rotation[mask], kp[:, HEAD] - target)
        self.offset[mask] = head_to_target - self.paths[self.clip[mask], 0]

    def actions(self, env: HammerEnv) -> np.ndarray:
        """``(N, 6)`` cartesian actions for the envs' current episode steps."""
        t, c = env.episode_step, self.clip
        k = np.minimum(t, self.lengths[c] - 1)
        fade = np.clip(1.0 - t / self.fade_steps, 0.0, 1.0)[:, None]
        head, target = env.keypoints()[:, HEAD], env.targets()
        to_world = np.transpose(self.rotation, (0, 2, 1))  # strike plane -> world
        wanted = target + np.einsum("nij,nj->ni", to_world, self.paths[c, k] + fade * self.offset)
        v_plane = self.velocity[c, k] - (t < self.fade_steps)[:, None] * self.offset / self.fade_steps
        v = np.einsum("nij,nj->ni", to_world, v_plane) + self.gain * (wanted - head)
        to_nail = target - head
        finish = self.final_speed[c, None] * to_nail / np.maximum(np.linalg.norm(to_nail, axis=1, keepdims=True), 1e-6)
        v = np.where((t >= self.lengths[c] - 1)[:, None], finish, v)
        a = np.zeros((env.num_envs, 6))
        a[:, :3] = v / env.cfg.head_speed
        return a


def clip_head_paths(clips: list, frame_dt: float) -> list[np.ndarray]:
    """The head paths of loaded ``clips`` (head minus target, m), one frame every ``frame_dt`` s of clip time."""
    return [clip_features(c, frame_dt)[:, HEAD_POSITION] for c in clips]


def demonstrations(env: HammerEnv, tracker: ClipTracker, episodes: int, seed: int, noise: float = 0.0,
                   correlation: float = 0.0) -> tuple[np.ndarray, np.ndarray, float]:
    """Run ``tracker`` until ``episodes`` episodes have ended; the observations ``(M, obs_dim)``,
    the tracker's actions ``(M, 6)`` and the fraction of episodes that knocked.

    The arm executes the actions plus AR(1) noise of std ``noise`` (action units; ``correlation``
    from step to step) while the tracker's own actions are recorded (DART, Laskey et al., 2017):
    the demonstrations then also show how to come back to the path, which a clone needs, since its
    small errors take it off the tracker's states."""
    rng = np.random.default_rng(seed)
    obs = env.reset(seed=seed)
    tracker.start(env, np.ones(env.num_envs, bool), rng)
    all_obs, all_act, ended, knocked = [], [], 0, 0
    drift = rng.standard_normal((env.num_envs, 6))
    while ended < episodes:
        a = tracker.actions(env)
        all_obs.append(obs)
        all_act.append(a)
        drift = correlation * drift + np.sqrt(1.0 - correlation**2) * rng.standard_normal(drift.shape)
        obs, _, terminated, truncated, info = env.step(a + noise * drift)
        done = terminated | truncated
        ended += int(done.sum())
        knocked += int(info["success"].sum())
        if done.any():
            tracker.start(env, done, rng)
    return np.concatenate(all_obs), np.concatenate(all_act).astype(np.float32), knocked / max(ended, 1)


class BCAnchor:
    """After each PPO update, ``steps`` Adam steps of the behaviour-cloning loss on the
    demonstrations (DAPG-style, Rajeswaran et al., 2018): PPO improves the strike while the
    actor stays near the clips' swing instead of drifting off it.

    Across processes (``ranks``) each rank draws its own batches (give each its own ``seed``) and
    the gradients are averaged: one step on a K times larger batch, and the actor stays the same
    on every rank."""

    def __init__(self, actor, obs: np.ndarray, actions: np.ndarray, steps: int, learning_rate: float,
                 batch_size: int = 1024, seed: int = 0, ranks: distributed.Ranks = distributed.SINGLE) -> None:
        self.actor, self.steps, self.batch_size = actor, int(steps), int(batch_size)
        self.x, self.y = torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(actions)
        params = [p for name, p in actor.named_parameters() if "std" not in name]
        self.opt = torch.optim.Adam(params, lr=learning_rate)
        self.params, self.ranks = params, ranks
        self.generator = torch.Generator().manual_seed(seed)

    def step(self, learning_rate: float | None = None) -> float:
        """The anchor's gradient steps (at ``learning_rate`` if given); the last batch's loss."""
        if learning_rate is not None:
            for group in self.opt.param_groups:
                group["lr"] = learning_rate
        loss = torch.tensor(float("nan"))
        for _ in range(self.steps):
            idx = torch.randint(len(self.x), (min(self.batch_size, len(self.x)),), generator=self.generator)
            mean = self.actor(TensorDict({"policy": self.x[idx]}, batch_size=[len(idx)]))
            loss = torch.nn.functional.mse_loss(mean, self.y[idx])
            self.opt.zero_grad()
            loss.backward()
            distributed.average_gradients(self.params, self.ranks)
            self.opt.step()
        return float(loss.detach())


def behaviour_clone(actor, obs: np.ndarray, actions: np.ndarray, steps: int, learning_rate: float,
                    batch_size: int = 1024, seed: int = 0) -> float:
    """Fit the actor's mean action to ``actions`` (MSE, Adam); its observation normaliser first
    takes the demonstrations' statistics. Returns the last batch's loss."""
    actor.update_normalization(TensorDict({"policy": torch.as_tensor(obs, dtype=torch.float32)}, batch_size=[len(obs)]))
    return BCAnchor(actor, obs, actions, steps, learning_rate, batch_size, seed).step()


@dataclass
class Demonstrations:
    """The clip tracker's demonstrations: observations ``(M, obs_dim)``, actions ``(M, 6)`` and
    the fraction of its episodes that knocked."""

    obs: np.ndarray
    actions: np.ndarray
    knocks: float


def collect_demonstrations(env_cfg: EnvConfig, clips: list, time_scale: float, bc: CloningConfig, seed: int,
                           noise_correlation: float = 0.0) -> Demonstrations:
    """The clip tracker's demonstrations (``bc``, cartesian actions) from the home pose in an env of
    ``env_cfg`` (reference starts off), the clips played ``time_scale`` times slower."""
    env = HammerEnv(dataclasses.replace(env_cfg, start_pose_fraction=0.0), seed=seed)
    paths = clip_head_paths(clips, env_cfg.control_dt / time_scale)
    tracker = ClipTracker(paths, env.num_envs, env_cfg.control_dt, bc.gain, bc.fade_steps)
    return Demonstrations(*demonstrations(env, tracker, bc.episodes, seed, bc.noise, noise_correlation))


def warm_start(actor, demos: Demonstrations, bc: CloningConfig, seed: int) -> dict[str, float]:
    """Clone the clip tracker into ``actor`` (``bc.steps`` Adam steps); its figures."""
    loss = behaviour_clone(actor, demos.obs, demos.actions, bc.steps, bc.learning_rate, seed=seed)
    return {"bc/demo_knocks": demos.knocks, "bc/demo_steps": float(len(demos.obs)), "bc/loss": loss}
