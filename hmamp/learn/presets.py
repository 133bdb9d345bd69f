"""The training presets: ``quick`` (smoke tests), ``prior`` (the default: the motion prior alone,
as in the paper), ``prior-unlimited`` (the same on the authors' arm without speed limits),
``clone`` (the clone accelerator, beyond the paper), ``paper`` (the authors' scale)."""

from __future__ import annotations

from hmamp.errors import UserError
from hmamp.learn.config import TrainConfig
from hmamp.motion.clip import ARM_START_HEIGHT
from hmamp.sim.env_config import EnvConfig

FORCE_SCALE = 500.0  # N, F_d of the CPU recipes (SPEC: 100 N, which every knock saturates)


def quick() -> TrainConfig:
    """A few seconds of training on 16 envs: for tests and a first look."""
    cfg = TrainConfig(env=EnvConfig(num_envs=16), num_iterations=10, num_steps_per_env=24, save_interval=5)
    cfg.ppo.num_learning_epochs = 2
    cfg.ppo.num_mini_batches = 2
    cfg.amp.batch_size = 128
    cfg.amp.replay_size = 10_000
    return cfg


def clone() -> TrainConfig:
    """The clone accelerator: beyond the paper, the clips also reach the policy as actions to
    imitate (``hmamp train --preset clone``). Versus the paper:

    * the actor starts as a clone of the reference clips (``bc.steps``, :mod:`hmamp.learn.cloning`):
      a Cartesian tracker follows the clips' head paths from the home pose and the actor is
      fitted to its actions; PPO then trains the critic alone for 20 iterations and both, the
      actor at a low rate (2e-5) with a small exploration noise (std 0.1, correlated across
      steps), the critic at its own 5e-4 (``ppo.critic_learning_rate``); after each PPO update
      one weak cloning step (1e-5, ``bc.anchor_steps``). The RL-noAMP baseline has no clone
      (:func:`hmamp.learn.config.rl_noamp`);
    * actions are the hammer head's velocity and the hammer's angular velocity
      (``env.action_mode = "cartesian"``), turned into joint motion under the Gen3's limits;
    * the discriminator sees the head's path relative to the nail over 40 frames
      (``motion.features = "head"``, ``motion.history = 40``), the clips from where their wind-up
      passes the arm's start height, played 3x slower;
    * the style is judged every step and paid at the knock (``style_payout = "knock"``, weight 12);
    * the goal reward rebalanced (SPEC 3): the knock pays w_force = 200 times min(F / F_d, 1)
      with F_d = FORCE_SCALE, undiscounted for its first 60 steps (``env.force_budget_steps``);
      the dense distance term w_distance = 1 keeps the force term 200x above it;
    * networks half the paper's width (actor and critic [256, 128, 64], discriminator [512, 256]):
      on a CPU the PPO update and the discriminator cost more than the physics.
    """
    cfg = TrainConfig(num_iterations=500, env=EnvConfig(num_envs=128, w_force=200.0, w_distance=1.0, force_scale=FORCE_SCALE,
                                                         action_mode="cartesian", force_budget_steps=60))
    cfg.amp.grad_penalty, cfg.amp.learning_rate, cfg.amp.num_updates = 40.0, 2e-5, 1
    cfg.motion.features, cfg.motion.history, cfg.motion.upswing_height, cfg.motion.time_scale = "head", 40, ARM_START_HEIGHT, 3.0
    cfg.style_payout, cfg.style_weight = "knock", 12.0
    cfg.bc.steps, cfg.bc.anchor_steps, cfg.bc.anchor_learning_rate = 1000, 1, 1e-5
    cfg.ppo.init_std, cfg.ppo.noise_correlation, cfg.ppo.learning_rate = 0.1, 0.9, 2e-5
    cfg.ppo.critic_learning_rate = 5e-4
    cfg.ppo.actor_hidden_dims = cfg.ppo.critic_hidden_dims = (256, 128, 64)
    cfg.amp.hidden_dims = (512, 256)
    return cfg


def prior() -> TrainConfig:
    """The motion prior alone (SPEC 5): the clips reach the policy only through the style reward.

    No cloning, no anchor, no reward computed from the clips but the discriminator's. On top of
    SPEC 5, each an option of the AMP literature or of SPEC 3:

    * reference state initialisation: half of the training episodes start at a random frame of a
      clip, moving with the clip's velocities (``env.start_pose_fraction``,
      ``env.start_pose_velocity``); evaluation always starts from the home pose;
    * a blow on the beat (``env.strike_after_steps = 75``, 1.5 s): a knock before it is a
      failure; the style is paid every step before the beat and after it only at the knock that
      ends the episode (``style_payout = "beat"``, :mod:`hmamp.tasks.hammer.rewards`);
    * the discriminator judges the arm and the tool (all 17 ``amp_features``) over 10 frames, the
      clips played 5x slower (within the Gen3's speed limits);
    * actions are the head's twist (``env.action_mode = "cartesian"``) with exploration noise
      correlated across steps; the goal reward rebalanced as in ``clone``, the knock undiscounted
      over the whole episode (``env.force_budget_steps``), and the aim term (``env.w_aim``);
    * 256 envs, a discriminator step skipped while its batch already tells clips from policy by
      more than ``amp.max_margin``;
    * a value head per reward, goal and style, their advantages mixed 1 : 1 (``ppo.style_share``);
    * looks every 50 iterations keep the best checkpoint (``look``, :mod:`hmamp.eval.looks`).

    Why each, and what the options that lost measured: docs/EXPERIMENTS.md.
    """
    # 1600 iterations (9.8 M env steps): past where the held-out runs met the skill (docs/EXPERIMENTS.md)
    cfg = TrainConfig(num_iterations=1600, env=EnvConfig(
        num_envs=256, w_force=200.0, w_distance=1.0, force_scale=FORCE_SCALE, action_mode="cartesian",
        force_budget_steps=150, strike_after_steps=75, start_pose_fraction=0.5, start_pose_velocity=True, w_aim=1.0))
    cfg.motion.features, cfg.motion.history, cfg.motion.time_scale = "all", 10, 5.0
    cfg.amp.grad_penalty, cfg.amp.learning_rate, cfg.amp.num_updates = 40.0, 2e-5, 1
    cfg.amp.max_margin = 1.3
    cfg.look.every = 50
    # by here nine of the ten measured held-out runs had met the skill (docs/EXPERIMENTS.md)
    cfg.look.warn_after_steps = 8_300_000
    cfg.style_weight, cfg.style_payout = 2.0, "beat"
    cfg.ppo.init_std, cfg.ppo.noise_correlation, cfg.ppo.learning_rate = 0.5, 0.9, 5e-4
    cfg.ppo.style_share = 0.5
    cfg.ppo.actor_hidden_dims = cfg.ppo.critic_hidden_dims = (256, 128, 64)
    cfg.amp.hidden_dims = (512, 256)
    return cfg


def prior_unlimited() -> TrainConfig:
    """The ``prior`` recipe on the authors' simulated arm (``env.arm = "unlimited"``: no joint speed
    limits, torques up to their actuator gears), the clips played at their own speed
    (``motion.time_scale = 1``): the 5x slow-down of ``prior`` only brings the person's swing within
    the Gen3's speed limits. For Table I as the authors measured it (docs/EXPERIMENTS.md)."""
    cfg = prior()
    cfg.env.arm = "unlimited"
    cfg.motion.time_scale = 1.0
    return cfg


def paper() -> TrainConfig:
    """The authors' settings (SPEC 4-5): 2048 envs, 60,000 iterations, a GPU if there is one, their
    arm without speed limits (``env.arm = "unlimited"``)."""
    cfg = TrainConfig(env=EnvConfig(num_envs=2048, arm="unlimited"), num_iterations=60_000, save_interval=500, device="auto")
    cfg.amp.grad_penalty = 10.0
    cfg.amp.replay_size = 1_000_000
    cfg.amp.batch_size = 4096
    cfg.reward_dt_scale = True
    cfg.ppo.num_learning_epochs, cfg.ppo.num_mini_batches = 5, 4
    cfg.ppo.learning_rate, cfg.ppo.schedule, cfg.ppo.desired_kl = 1e-3, "adaptive", 0.01
    cfg.ppo.use_clipped_value_loss = True
    return cfg


PRESETS = {"quick": quick, "clone": clone, "prior": prior, "prior-unlimited": prior_unlimited, "paper": paper}


def preset(name: str) -> TrainConfig:
    """A fresh :class:`TrainConfig` of preset ``name`` (a key of :data:`PRESETS`)."""
    if name not in PRESETS:
        raise UserError(f"unknown preset {name!r}, choose from {', '.join(PRESETS)}", "--preset")
    return PRESETS[name]()
