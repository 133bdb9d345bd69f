"""Training configuration: typed dataclasses and the presets ``quick``, ``cpu`` and ``paper``.

Every run saves its full :class:`TrainConfig` as ``config.yaml``; any field can be overridden
from the command line with ``--set a.b=value`` (``hmamp.config.override``).
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field

from hmamp.errors import UserError
from hmamp.sim.env import EnvConfig


@dataclass
class PPOConfig:
    """PPO (rsl-rl-lib) and the actor/critic networks."""

    actor_hidden_dims: tuple[int, ...] = (512, 256, 128)
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    obs_normalization: bool = True
    init_std: float = 0.5  # initial action std (the env scales actions by 0.5 rad)
    min_std: float = 0.05  # the std floor: the learnable std is clamped to [min_std, max_std]
    max_std: float = 2.0
    # AR(1) coefficient of the exploration noise from one control step to the next (0 = white,
    # rsl-rl's Gaussian); see hmamp.learn.exploration.
    noise_correlation: float = 0.0
    num_learning_epochs: int = 4
    num_mini_batches: int = 2
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.005
    learning_rate: float = 5e-4
    # The critic's own Adam rate (0 = learning_rate: rsl-rl steps actor and critic with one
    # optimizer). A low actor rate protects a cloned actor; the critic it starves then learns the
    # knock's value over hundreds of iterations. "fixed" schedule only.
    critic_learning_rate: float = 0.0
    max_grad_norm: float = 1.0
    # rsl-rl bootstraps the return at a time-out with the value of the state before it (as if the
    # episode went on). The episode's time is observed and a knock after the limit counts for
    # nothing, so the limit is part of the task: False ends the return there (a bootstrapped
    # time-out is worth r / (1 - gamma) to the critic, a reward for running out the clock).
    bootstrap_timeouts: bool = True
    use_clipped_value_loss: bool = False  # clipping stalls the critic on knock-sized returns
    schedule: str = "fixed"  # "fixed" or "adaptive" (KL-driven; it pinned the rate at 1e-5 here)
    desired_kl: float = 0.01


@dataclass
class AMPConfig:
    """The discriminator and its training."""

    history: int = 5  # H: a window is H + 1 frames (s = first H, s' = last H)
    # "all" 17 amp_features, "tool" (tool axis + head direction), "swing" (tool + head place),
    # "head" (the head's place relative to the target only: its path); hmamp.learn.runner
    features: str = "all"
    hidden_dims: tuple[int, ...] = (1024, 512)
    activation: str = "elu"
    normalize_inputs: bool = True
    learning_rate: float = 1e-4
    weight_decay_trunk: float = 1e-4
    weight_decay_head: float = 1e-2
    grad_penalty: float = 1.0  # w_gp (the paper: 1; the authors' code: 10)
    num_updates: int = 2  # discriminator gradient steps per iteration
    batch_size: int = 512  # reference and policy windows per step (each)
    replay_size: int = 100_000  # policy windows kept
    gamma_d: float = 0.25  # style reward r_s = max(0, 1 - gamma_d (D - 1)^2)
    # Play the reference clips this many times slower (> 1). A person turns the hammer at
    # 13-17 rad/s (the five published clips), several times what the Gen3's joint speed limits
    # allow (~4 rad/s over its pitch joints); slowed down, the human swing becomes one the arm
    # can perform.
    time_scale: float = 1.0
    # Pad reference windows as the policy's are at an episode start (its first frame repeated),
    # in the same proportion: otherwise the padding alone tells the policy's first H windows
    # apart and their style reward is low whatever the arm does (hmamp.learn.amp.AMP).
    pad_reference: bool = True
    # m: the clips start where the head, winding up, first stands this high above the strike
    # point (0 = whole clips). The published clips start with the hammer on the nail; the arm
    # starts 0.275 m above it, so a clip's first frames are a motion it cannot meet from its start.
    upswing_height: float = 0.0


@dataclass
class TrainConfig:
    """One training run: environment, PPO, AMP and runner settings."""

    env: EnvConfig = field(default_factory=lambda: EnvConfig(num_envs=128))
    ppo: PPOConfig = field(default_factory=PPOConfig)
    amp: AMPConfig = field(default_factory=AMPConfig)
    num_iterations: int = 500
    num_steps_per_env: int = 24  # rollout length per iteration, control steps
    save_interval: int = 50  # iterations between checkpoints (and one at the end)
    seed: int = 0
    goal_weight: float = 0.6  # alpha_g
    style_weight: float = 0.4  # beta_s; 0 = no style reward, no discriminator at all (see rl_noamp)
    # Style curriculum: beta_s is 0 until this iteration, then ramps linearly to style_weight
    # over style_ramp_iterations (the discriminator trains from the start either way).
    style_ramp_start: int = 0
    style_ramp_iterations: int = 0
    # Stage 2 (0 = none): from this iteration on, the mix is stage2_goal_weight * r_g +
    # stage2_style_weight * r_s (a stronger style term once the knock is mastered).
    stage2_start: int = 0
    stage2_goal_weight: float = 0.3
    stage2_style_weight: float = 1.0
    # The style reward counts in the first style_steps control steps of an episode only (0 = all).
    # The episode ends on the knock, so an unlimited style reward is an alive bonus: a strong
    # one pays more for holding a human-like wind-up than for striking from it. Limited to the
    # strike's time budget (env.force_budget_steps), the style shapes the strike instead.
    style_steps: int = 0
    # Style-gated knock: the knock's force reward is multiplied by (1 - g) + g * (the episode's
    # mean style reward up to the knock), g = knock_style_gate (0 = off). The style then pays
    # at the strike, for the whole swing that led to it, instead of per step alive.
    knock_style_gate: float = 0.0
    # At a knock, also pay what the episode's style would have earned until its time limit at
    # the episode's mean style reward (discounted): ending the episode by knocking then costs no
    # style reward, so a strong style term cannot make holding a wind-up pay more than striking.
    knock_style_bonus: bool = False
    # The same at a failure (a contact that ends the episode): the style then pays by the mean
    # quality of the motion, not by its length, so a strike that misses costs no style reward.
    failure_style_bonus: bool = False
    # "step": the style reward is paid every step (SPEC 3). "knock": it is judged every step but
    # paid only at a knock, as beta * (the episode's mean style) * sum_{k<L} gamma^k (L the step
    # limit), inside env.force_budget_steps undiscounted like the force term: a held wind-up then
    # earns nothing, and a human-like swing makes the knock worth more than a straight push, by as
    # much as a whole episode of style reward.
    style_payout: str = "step"
    # Behaviour-cloning warm start (hmamp.learn.warm_start; cartesian actions only): before the
    # first iteration the actor is fitted in bc_steps Adam steps (0 = off) to a Cartesian tracker
    # of the reference clips' head paths, bc_episodes episodes of it from the home pose.
    bc_steps: int = 0
    bc_episodes: int = 256
    bc_learning_rate: float = 1e-3
    bc_gain: float = 5.0  # 1/s, the tracker's position gain
    bc_fade_steps: int = 20  # control steps over which the start's offset from the clip fades
    bc_noise: float = 0.3  # std of the noise on the demonstrations' executed actions (action units)
    bc_critic_iterations: int = 20  # iterations after the warm start in which PPO trains the critic only
    # After each PPO update, this many Adam steps of the cloning loss on the demonstrations (0 =
    # off): the actor stays anchored to the clips' swing while PPO improves the strike.
    bc_anchor_steps: int = 0
    bc_anchor_learning_rate: float = 2e-5
    # 0 = a constant anchor; else its learning rate falls linearly to 0 over this many iterations
    # after the critic-first ones, and PPO and the style reward alone act from then on (measured:
    # they did not keep the knock, README *What training achieves today*).
    bc_anchor_decay_iterations: int = 0
    reward_dt_scale: bool = False  # multiply the mixed reward by the control period (legged_gym)
    motions: list[str] = field(default_factory=list)  # clip files or folders; [] = the built-in clip
    device: str = "cpu"  # torch device of the networks: "cpu", "cuda", "auto"
    torch_threads: int = 0  # 0 = all CPU cores


def _quick() -> TrainConfig:
    cfg = TrainConfig(env=EnvConfig(num_envs=16), num_iterations=10, num_steps_per_env=24, save_interval=5)
    cfg.ppo.num_learning_epochs = 2
    cfg.ppo.num_mini_batches = 2
    cfg.amp.batch_size = 128
    cfg.amp.replay_size = 10_000
    return cfg


FORCE_SCALE = 500.0  # N, F_d of the cpu recipe (SPEC: 100 N, which every knock saturates)


def _cpu() -> TrainConfig:
    """The tuned CPU recipe (measured in the time-to-skill benchmark). Versus the paper:

    * the actor starts as a clone of the reference clips (``bc_steps``, hmamp.learn.warm_start):
      a Cartesian tracker follows the clips' head paths from the home pose and the actor is
      fitted to its actions; PPO then trains the critic alone for 20 iterations and both, the
      actor at a low rate (2e-5) with a small exploration noise (std 0.1, correlated across
      steps), the critic at its own 5e-4 (``ppo.critic_learning_rate``: at the actor's rate the
      critic lagged and the knocks drifted late, past the time limit, after 6-8 minutes); after
      each PPO update one weak cloning step (1e-5, ``bc_anchor_steps``). The clone gives HMAMP
      and its style-0 ablation the swing at first; the style reward is what keeps it (measured:
      the ablation drops it for a short strike within 10 minutes, HMAMP keeps it; without the weak
      anchor HMAMP drops it too). The RL-noAMP baseline has no clone (:func:`rl_noamp`).
      Without the warm start no recipe we measured found the wind-up and the strike together
      within 10 minutes;
    * actions are the hammer head's velocity and the hammer's angular velocity
      (``env.action_mode = "cartesian"``), turned into joint motion under the Gen3's limits;
    * the discriminator sees the head's path relative to the nail over 40 frames
      (``amp.features = "head"``, ``amp.history = 40``), the clips from where their wind-up
      passes the arm's start height, played 3x slower (the arm cannot turn the hammer as fast
      as a person);
    * the style is judged every step and paid at the knock (``style_payout = "knock"``, weight
      12): a held wind-up earns nothing, a more human-like swing makes the knock worth more;
    * the goal reward rebalanced (SPEC 3): the knock pays w_force = 200 (not 1e5, whose 1e5-scale
      returns stall the critic) times min(F / F_d, 1) with F_d = FORCE_SCALE, undiscounted for
      its first 60 steps (``env.force_budget_steps``: a knock by 1.2 s is worth the same, a later
      one less); the dense distance term w_distance = 1 keeps the force term 200x above it
      (hovering must not pay);
    * networks half the paper's width (actor and critic [256, 128, 64], discriminator [512, 256]):
      on a CPU the PPO update and the discriminator cost more than the physics; at the paper's
      widths training ran at 0.34 of the env-only rate, at these 0.56, with the same skill.

    Measured in the README (*What training achieves today*).
    """
    cfg = TrainConfig(num_iterations=500, env=EnvConfig(num_envs=128, w_force=200.0, w_distance=1.0, force_scale=FORCE_SCALE,
                                                         action_mode="cartesian", force_budget_steps=60))
    cfg.amp.grad_penalty, cfg.amp.learning_rate, cfg.amp.num_updates = 40.0, 2e-5, 1
    cfg.amp.features, cfg.amp.history, cfg.amp.upswing_height, cfg.amp.time_scale = "head", 40, 0.275, 3.0
    cfg.style_payout, cfg.style_weight = "knock", 12.0
    cfg.bc_steps, cfg.bc_anchor_steps, cfg.bc_anchor_learning_rate = 1000, 1, 1e-5
    cfg.ppo.init_std, cfg.ppo.noise_correlation, cfg.ppo.learning_rate = 0.1, 0.9, 2e-5
    cfg.ppo.critic_learning_rate = 5e-4
    cfg.ppo.actor_hidden_dims = cfg.ppo.critic_hidden_dims = (256, 128, 64)
    cfg.amp.hidden_dims = (512, 256)
    return cfg


def _paper() -> TrainConfig:
    cfg = TrainConfig(env=EnvConfig(num_envs=2048), num_iterations=60_000, save_interval=500, device="auto")
    cfg.amp.grad_penalty = 10.0
    cfg.amp.replay_size = 1_000_000
    cfg.amp.batch_size = 4096
    cfg.reward_dt_scale = True
    cfg.ppo.num_learning_epochs, cfg.ppo.num_mini_batches = 5, 4
    cfg.ppo.learning_rate, cfg.ppo.schedule, cfg.ppo.desired_kl = 1e-3, "adaptive", 0.01
    cfg.ppo.use_clipped_value_loss = True
    return cfg


PRESETS = {"quick": _quick, "cpu": _cpu, "paper": _paper}


def preset(name: str) -> TrainConfig:
    """A fresh :class:`TrainConfig` of preset ``name`` (``quick``, ``cpu`` or ``paper``)."""
    if name not in PRESETS:
        raise UserError(f"unknown preset {name!r}, choose from {', '.join(PRESETS)}", "--preset")
    return PRESETS[name]()


def validate(cfg: TrainConfig) -> TrainConfig:
    """Refuse values that would fail later, with a one-line error naming the option."""
    checks = [
        (cfg.env.num_envs >= 1, "env.num_envs", "must be >= 1"),
        (cfg.num_iterations >= 1, "num_iterations", "must be >= 1"),
        (cfg.num_steps_per_env >= 1, "num_steps_per_env", "must be >= 1"),
        (cfg.save_interval >= 1, "save_interval", "must be >= 1"),
        (cfg.style_weight >= 0, "style_weight", "must be >= 0"),
        (cfg.goal_weight >= 0, "goal_weight", "must be >= 0"),
        (cfg.amp.history >= 1, "amp.history", "must be >= 1"),
        (cfg.amp.time_scale > 0, "amp.time_scale", "must be > 0"),
        (cfg.amp.upswing_height >= 0, "amp.upswing_height", "must be >= 0 (m)"),
        (cfg.style_ramp_start >= 0, "style_ramp_start", "must be >= 0"),
        (cfg.stage2_start >= 0, "stage2_start", "must be >= 0"),
        (cfg.style_steps >= 0, "style_steps", "must be >= 0"),
        (0.0 <= cfg.knock_style_gate <= 1.0, "knock_style_gate", "must be in [0, 1]"),
        (cfg.style_payout in ("step", "knock"), "style_payout", "must be 'step' or 'knock'"),
        (cfg.stage2_goal_weight >= 0 and cfg.stage2_style_weight >= 0, "stage2_goal_weight", "weights must be >= 0"),
        (cfg.amp.features in ("all", "tool", "swing", "head"), "amp.features", "must be 'all', 'tool', 'swing' or 'head'"),
        (0.0 <= cfg.env.start_pose_fraction <= 1.0, "env.start_pose_fraction", "must be in [0, 1]"),
        (cfg.env.start_pose_pitch in ("clip", "level"), "env.start_pose_pitch", "must be 'clip' or 'level'"),
        (cfg.env.relative_scale > 0, "env.relative_scale", "must be > 0 (rad)"),
        (cfg.env.head_speed > 0 and cfg.env.turn_rate > 0, "env.head_speed", "head_speed and turn_rate must be > 0"),
        (cfg.env.null_gain >= 0, "env.null_gain", "must be >= 0 (1/s)"),
        (cfg.bc_steps >= 0 and cfg.bc_episodes >= 1, "bc_steps", "bc_steps must be >= 0 and bc_episodes >= 1"),
        (cfg.bc_anchor_steps >= 0 and cfg.bc_anchor_learning_rate > 0, "bc_anchor_steps",
         "bc_anchor_steps must be >= 0 and bc_anchor_learning_rate > 0"),
        (cfg.bc_anchor_decay_iterations >= 0, "bc_anchor_decay_iterations", "must be >= 0"),
        (cfg.bc_anchor_steps == 0 or cfg.env.action_mode == "cartesian", "bc_anchor_steps",
         "the anchor needs env.action_mode=cartesian"),
        (cfg.bc_steps == 0 or cfg.env.action_mode == "cartesian", "bc_steps", "the warm start needs env.action_mode=cartesian"),
        (cfg.bc_learning_rate > 0 and cfg.bc_gain >= 0 and cfg.bc_noise >= 0, "bc_learning_rate",
         "bc_learning_rate must be > 0, bc_gain and bc_noise >= 0"),
        (cfg.style_ramp_iterations >= 0, "style_ramp_iterations", "must be >= 0"),
        (cfg.amp.replay_size >= 1, "amp.replay_size", "must be >= 1"),
        (cfg.amp.batch_size >= 1, "amp.batch_size", "must be >= 1"),
        (cfg.amp.num_updates >= 0, "amp.num_updates", "must be >= 0"),
        (len(cfg.amp.hidden_dims) >= 1, "amp.hidden_dims", "needs at least one layer"),
        (len(cfg.ppo.actor_hidden_dims) >= 1, "ppo.actor_hidden_dims", "needs at least one layer"),
        (len(cfg.ppo.critic_hidden_dims) >= 1, "ppo.critic_hidden_dims", "needs at least one layer"),
        (0 < cfg.ppo.min_std <= cfg.ppo.max_std, "ppo.min_std", "needs 0 < min_std <= max_std"),
        (cfg.ppo.init_std > 0, "ppo.init_std", "must be > 0"),
        (0.0 <= cfg.ppo.noise_correlation < 1.0, "ppo.noise_correlation", "must be in [0, 1)"),
        (cfg.ppo.num_mini_batches >= 1, "ppo.num_mini_batches", "must be >= 1"),
        (cfg.ppo.num_mini_batches <= cfg.env.num_envs * cfg.num_steps_per_env, "ppo.num_mini_batches",
         "more minibatches than samples per iteration"),
        (cfg.ppo.num_learning_epochs >= 1, "ppo.num_learning_epochs", "must be >= 1"),
        (cfg.ppo.schedule in ("adaptive", "fixed"), "ppo.schedule", "must be 'adaptive' or 'fixed'"),
        (cfg.ppo.critic_learning_rate >= 0, "ppo.critic_learning_rate", "must be >= 0 (0 = ppo.learning_rate)"),
        (cfg.ppo.critic_learning_rate == 0 or cfg.ppo.schedule == "fixed", "ppo.critic_learning_rate",
         "needs ppo.schedule=fixed (the adaptive schedule sets one rate for both)"),
        (cfg.device in ("cpu", "cuda", "auto") or cfg.device.startswith("cuda:"), "device",
         "must be cpu, cuda, cuda:N or auto"),
        (cfg.torch_threads >= 0, "torch_threads", "must be >= 0"),
    ]
    for ok, where, what in checks:
        if not ok:
            value = _get(cfg, where)
            raise UserError(f"{what}, got {value!r}", where)
    return cfg


def _get(cfg: object, dotted: str) -> object:
    for part in dotted.split("."):
        cfg = getattr(cfg, part)
    return cfg


# How an actor without the clone explores: the cpu preset's std 0.1 and actor rate 2e-5 are set to
# fine-tune a clone of the clips; an actor that starts from random weights needs a wider search and
# larger steps to find the nail at all (the settings of a plain PPO learner, measured in the README).
SCRATCH_INIT_STD = 0.5
SCRATCH_LEARNING_RATE = 5e-4
# ... and needs more iterations: about the ones it made in the time-to-skill benchmark's 10
# training minutes on one core (1,088-1,140, three seeds), where it knocked in 92-100 % of the trials.
SCRATCH_ITERATIONS = 1100


def rl_noamp(cfg: TrainConfig) -> TrainConfig:
    """The RL-noAMP baseline of recipe ``cfg``: the same RL setup without the human motion prior
    (SPEC 8), so a copy with every way the clips reach the policy removed.

    That is the style reward (``style_weight = 0``) and, where the recipe has them, the warm-start
    clone of the clips and its anchor (``bc_steps``, ``bc_anchor_steps``) and the reference starts
    (``env.start_pose_fraction``). A recipe that clones the clips hands the human swing on through
    the clone even at style weight 0: its style-0 twin (``--style-weight 0``) is an ablation of the
    style reward, not a learner that never saw a person hammer. Where the clone goes, the actor
    starts from random weights and explores as a fresh PPO learner (``SCRATCH_INIT_STD``,
    ``SCRATCH_LEARNING_RATE``) for at least ``SCRATCH_ITERATIONS``. Environment, rewards,
    networks and critic stay the same.
    """
    out = copy.deepcopy(cfg)
    out.style_weight, out.bc_anchor_steps, out.env.start_pose_fraction = 0.0, 0, 0.0
    if cfg.bc_steps > 0:
        out.bc_steps, out.ppo.init_std, out.ppo.learning_rate = 0, SCRATCH_INIT_STD, SCRATCH_LEARNING_RATE
        out.num_iterations = max(cfg.num_iterations, SCRATCH_ITERATIONS)
    return out


def replace_env(cfg: TrainConfig, **changes: object) -> TrainConfig:
    """A copy of ``cfg`` with some ``EnvConfig`` fields changed."""
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, **changes))
