"""Training configuration: typed dataclasses, one validation pass, the RL-noAMP recipe.

Every run saves its full :class:`TrainConfig` as ``config.yaml``; any field can be overridden
from the command line with ``--set a.b=value`` (``hmamp.config.override``). Every field is
documented in its class's ``Attributes`` (``tests/test_config_fields.py`` holds the list); the
presets (``quick``, ``clone``, ``prior``, ``paper``) are in :mod:`hmamp.learn.presets`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

from hmamp import tasks
from hmamp.errors import UserError
from hmamp.motion.features import FEATURE_DIM, HEAD_OFFSET, HEAD_POSITION, TOOL_AXIS
from hmamp.sim.env_config import EnvConfig


@dataclass
class PPOConfig:
    """PPO (rsl-rl-lib) and the actor/critic networks.

    Attributes:
        actor_hidden_dims: actor MLP hidden sizes (the paper: [512, 256, 128]).
        critic_hidden_dims: critic MLP hidden sizes.
        activation: hidden activation (rsl_rl name).
        obs_normalization: running mean/std normalisation of the observations.
        init_std: initial action std (the env scales actions by 0.5 rad).
        min_std: the std floor: the learnable std is clamped to [min_std, max_std].
        max_std: the std ceiling.
        noise_correlation: AR(1) coefficient of the exploration noise from one control step to
            the next (0 = white, rsl-rl's Gaussian); see :mod:`hmamp.learn.exploration`.
        num_learning_epochs: passes over each rollout.
        num_mini_batches: minibatches per pass.
        clip_param: PPO's ratio clip.
        gamma: discount.
        lam: GAE lambda.
        value_loss_coef: weight of the value loss.
        entropy_coef: weight of the entropy bonus.
        learning_rate: Adam rate (actor, and critic unless ``critic_learning_rate``).
        critic_learning_rate: the critic's own Adam rate (0 = learning_rate). A low actor rate
            protects a cloned actor; the critic it starves then learns the knock's value over
            hundreds of iterations. "fixed" schedule only.
        max_grad_norm: gradient clip.
        use_clipped_value_loss: PPO's clipped value loss (on only in ``paper``; why: docs/EXPERIMENTS.md).
        schedule: "fixed" or "adaptive" (the learning rate steered by the KL to ``desired_kl``).
        desired_kl: the adaptive schedule's KL target.
        style_share: 0 = one critic of the summed reward (rsl-rl's PPO). In (0, 1): a value head
            per reward, goal and style; their advantages standardised each and mixed
            ``(1 - style_share) * goal + style_share * style`` (:mod:`hmamp.learn.ppo`). Ignored
            without a style reward (``style_weight = 0``), so a style-0 control changes nothing else.
            The ``prior`` preset's share and the shares tried: docs/EXPERIMENTS.md.
    """

    actor_hidden_dims: tuple[int, ...] = (512, 256, 128)
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    obs_normalization: bool = True
    init_std: float = 0.5
    min_std: float = 0.05
    max_std: float = 2.0
    noise_correlation: float = 0.0
    num_learning_epochs: int = 4
    num_mini_batches: int = 2
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.005
    learning_rate: float = 5e-4
    critic_learning_rate: float = 0.0
    max_grad_norm: float = 1.0
    use_clipped_value_loss: bool = False
    schedule: str = "fixed"
    desired_kl: float = 0.01
    style_share: float = 0.0


# Which amp_features columns the discriminator sees (hmamp.motion.features layout).
_COLUMNS = list(range(FEATURE_DIM))
_TOOL, _HEAD = _COLUMNS[TOOL_AXIS] + _COLUMNS[HEAD_OFFSET], _COLUMNS[HEAD_POSITION]
AMP_FEATURE_SETS = {"all": _COLUMNS, "tool": _TOOL, "swing": _TOOL + _HEAD, "head": _HEAD}


@dataclass
class MotionConfig:
    """The human reference motion: which clips, and how the discriminator and the starts see them.

    Attributes:
        clips: clip files or folders ([] = the built-in synthetic clip); read once per run.
        history: H, a discriminator window is H + 1 frames (s = first H, s' = last H).
        features: which ``amp_features`` columns the discriminator sees: "all" 17; "tool" the
            tool axis and head direction; "swing" those and the head's place relative to the
            nail (m); "head" the head's place only, its path (:data:`AMP_FEATURE_SETS`).
        time_scale: play the clips this many times slower (> 1). A person turns the hammer at
            13-17 rad/s (the five published clips), several times what the Gen3's joint speed
            limits allow; slowed down, the human swing becomes one the arm can perform.
        upswing_height: m; the clips start where the head, winding up, first stands this high
            above the strike point (0 = whole clips). The published clips start with the hammer
            on the nail; the arm starts 0.275 m above it.
        speed_cap: m/s; each clip retimed so that its tool head never moves faster
            (:func:`hmamp.motion.retime.cap_head_speed`: the fast strokes slowed to it, the slow
            top of the swing in real time), before ``time_scale`` applies (0 = off).
    """

    clips: list[str] = field(default_factory=list)
    history: int = 5
    features: str = "all"
    time_scale: float = 1.0
    upswing_height: float = 0.0
    speed_cap: float = 0.0


@dataclass
class AMPConfig:
    """The discriminator and its training (SPEC 4).

    Attributes:
        hidden_dims: discriminator MLP hidden sizes (the paper: [1024, 512]).
        activation: hidden activation.
        normalize_inputs: running normalisation of the windows (reference and policy).
        learning_rate: Adam rate.
        weight_decay_trunk: L2 decay of the hidden layers (the authors: 1e-4).
        weight_decay_head: L2 decay of the output layer (the authors: 1e-2).
        grad_penalty: w_gp (the paper: 1; the authors' code: 10).
        num_updates: discriminator gradient steps per iteration.
        batch_size: reference and policy windows per step (each).
        replay_size: policy windows kept.
        gamma_d: style reward r_s = max(0, 1 - gamma_d (D - 1)^2).
        pad_reference: pad reference windows as the policy's are at an episode start (its
            first frame repeated), in the same proportion: otherwise the padding alone tells
            the policy's first H windows apart (:class:`hmamp.learn.amp.AMP`).
        max_margin: skip a gradient step whose batch the discriminator already tells apart by
            more than this (mean D on the clips minus mean D on the policy; D's targets are +1
            and -1, so 2 is full confidence). Holds the style reward at the strength it had when
            the arm learned to wind up, instead of letting it fade as D saturates. 0: off.
    """

    hidden_dims: tuple[int, ...] = (1024, 512)
    activation: str = "elu"
    normalize_inputs: bool = True
    learning_rate: float = 1e-4
    weight_decay_trunk: float = 1e-4
    weight_decay_head: float = 1e-2
    grad_penalty: float = 1.0
    num_updates: int = 2
    batch_size: int = 512
    replay_size: int = 100_000
    gamma_d: float = 0.25
    pad_reference: bool = True
    max_margin: float = 0.0


@dataclass
class CloningConfig:
    """Behaviour cloning of the clips (:mod:`hmamp.learn.cloning`): an opt-in accelerator beyond
    the paper's method, cartesian actions only.

    Attributes:
        steps: Adam steps of the warm start before the first iteration (0 = off): the actor is
            fitted to a Cartesian tracker of the clips' head paths.
        episodes: tracker episodes from the home pose that make the demonstrations.
        learning_rate: the warm start's Adam rate.
        gain: 1/s, the tracker's position gain.
        fade_steps: control steps over which the start's offset from the clip fades.
        noise: std of the noise on the demonstrations' executed actions (action units).
        critic_iterations: iterations after the warm start in which PPO trains the critic only.
        anchor_steps: Adam steps of the cloning loss after each PPO update (0 = off): the actor
            stays anchored to the clips' swing while PPO improves the strike.
        anchor_learning_rate: the anchor's Adam rate.
    """

    steps: int = 0
    episodes: int = 256
    learning_rate: float = 1e-3
    gain: float = 5.0
    fade_steps: int = 20
    noise: float = 0.3
    critic_iterations: int = 20
    anchor_steps: int = 0
    anchor_learning_rate: float = 2e-5


@dataclass
class LookConfig:
    """Looks at the policy during training, to keep its best checkpoint (:mod:`hmamp.eval.looks`).

    A run can meet the knock and the wind-up together and lose the wind-up later
    (docs/EXPERIMENTS.md), so the last policy is not always the best. Every ``every`` iterations rank 0 plays the deterministic policy from the home pose on
    ``trials`` nails of placement seed ``seed`` (the training env's randomisation and noise) and
    keeps it as ``policy_best.pt`` when it scores higher: min(knock rate, backswing rate) first,
    then their sum, then the lower head-path Frechet distance to the clips (``motion.clips``).
    It selects among the run's own checkpoints; nothing of it reaches the reward or the weights.

    Attributes:
        every: iterations between looks (0 = no looks).
        trials: nails per look.
        seed: placement seed of the looks (keep it apart from the seeds you report on).
        warn_after_steps: env steps after which a run that has had no look with knocks and
            wind-up both >= 95 % is warned that it may not get there (0 = never; the ``prior``
            preset's value: docs/EXPERIMENTS.md).
    """

    every: int = 0
    trials: int = 50
    seed: int = 1
    warn_after_steps: int = 0


@dataclass
class TrainConfig:
    """One training run.

    Attributes:
        env: the environment (:class:`hmamp.sim.env_config.EnvConfig`).
        ppo: PPO and the networks.
        motion: the reference clips and how they are read.
        amp: the discriminator.
        bc: behaviour cloning (off unless ``bc.steps`` or ``bc.anchor_steps``).
        look: looks at the policy during training that keep its best checkpoint (off unless ``look.every``).
        num_iterations: training iterations.
        num_steps_per_env: rollout length per iteration, control steps.
        save_interval: iterations between checkpoints (and one at the end).
        seed: the run's seed.
        goal_weight: alpha_g of r = alpha_g r_g + beta_s r_s.
        style_weight: beta_s; 0 = no style reward, no discriminator at all (see :func:`rl_noamp`).
        style_payout: "step": the style reward is paid every step (SPEC 3). "knock": judged every
            step but paid only at a knock, as beta_s * (the episode's mean style) * sum_{k<L}
            gamma^k (L the step limit), inside the env's strike time budget undiscounted like
            the force term: a held wind-up then earns nothing. "beat": every step before
            ``env.strike_after_steps``, after it only at the end by the blows (:mod:`hmamp.learn.style`).
        reward_dt_scale: multiply the mixed reward by the control period (legged_gym; ``paper``).
        init_from: a training checkpoint whose actor and critic (with their observation
            normalisers and the action std) start this run ("" = random weights); its optimizer,
            discriminator and counters are not taken. A curriculum: the task first, then the style.
        device: torch device of the networks: "cpu", "cuda", "cuda:N", "auto".
        torch_threads: torch CPU threads (0 = all cores, at most 8).
    """

    env: EnvConfig = field(default_factory=lambda: EnvConfig(num_envs=128))
    ppo: PPOConfig = field(default_factory=PPOConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    amp: AMPConfig = field(default_factory=AMPConfig)
    bc: CloningConfig = field(default_factory=CloningConfig)
    look: LookConfig = field(default_factory=LookConfig)
    num_iterations: int = 500
    num_steps_per_env: int = 24
    save_interval: int = 50
    seed: int = 0
    goal_weight: float = 0.6
    style_weight: float = 0.4
    style_payout: str = "step"
    reward_dt_scale: bool = False
    init_from: str = ""
    device: str = "cpu"
    torch_threads: int = 0


def validate(cfg: TrainConfig) -> TrainConfig:
    """Refuse values that would fail later, with a one-line error naming the option. The env's
    own fields are checked where the env is built (:func:`hmamp.sim.env_config.check_config`)."""
    p, a, m, bc = cfg.ppo, cfg.amp, cfg.motion, cfg.bc
    tasks.task(cfg.env.task)
    cartesian = cfg.env.action_mode == "cartesian"
    checks = [
        (cfg.num_iterations >= 1, "num_iterations", "must be >= 1"),
        (cfg.num_steps_per_env >= 1, "num_steps_per_env", "must be >= 1"),
        (cfg.save_interval >= 1, "save_interval", "must be >= 1"),
        (cfg.style_weight >= 0, "style_weight", "must be >= 0"),
        (cfg.goal_weight >= 0, "goal_weight", "must be >= 0"),
        (cfg.style_payout in ("step", "beat", "knock"), "style_payout", "must be 'step', 'beat' or 'knock'"),
        (cfg.style_payout != "beat" or cfg.env.strike_after_steps > 0, "style_payout",
         "'beat' needs env.strike_after_steps > 0"),
        (m.history >= 1, "motion.history", "must be >= 1"),
        (m.time_scale > 0, "motion.time_scale", "must be > 0"),
        (m.speed_cap >= 0, "motion.speed_cap", "must be >= 0 (m/s; 0 = off)"),
        (m.upswing_height >= 0, "motion.upswing_height", "must be >= 0 (m)"),
        (m.features in AMP_FEATURE_SETS, "motion.features", "must be 'all', 'tool', 'swing' or 'head'"),
        (bc.steps >= 0 and bc.episodes >= 1, "bc.steps", "bc.steps must be >= 0 and bc.episodes >= 1"),
        (bc.anchor_steps >= 0 and bc.anchor_learning_rate > 0, "bc.anchor_steps",
         "bc.anchor_steps must be >= 0 and bc.anchor_learning_rate > 0"),
        (bc.anchor_steps == 0 or cartesian, "bc.anchor_steps", "the anchor needs env.action_mode=cartesian"),
        (bc.steps == 0 or cartesian, "bc.steps", "the warm start needs env.action_mode=cartesian"),
        (bc.learning_rate > 0 and bc.gain >= 0 and bc.noise >= 0, "bc.learning_rate",
         "bc.learning_rate must be > 0, bc.gain and bc.noise >= 0"),
        (cfg.look.every >= 0 and cfg.look.trials >= 1, "look.every", "look.every must be >= 0 and look.trials >= 1"),
        (cfg.look.warn_after_steps >= 0, "look.warn_after_steps", "must be >= 0"),
        (a.replay_size >= 1, "amp.replay_size", "must be >= 1"),
        (a.batch_size >= 1, "amp.batch_size", "must be >= 1"),
        (a.num_updates >= 0, "amp.num_updates", "must be >= 0"),
        (0.0 <= a.max_margin <= 2.0, "amp.max_margin", "must be in [0, 2] (0: off)"),
        (len(a.hidden_dims) >= 1, "amp.hidden_dims", "needs at least one layer"),
        (len(p.actor_hidden_dims) >= 1, "ppo.actor_hidden_dims", "needs at least one layer"),
        (len(p.critic_hidden_dims) >= 1, "ppo.critic_hidden_dims", "needs at least one layer"),
        (0 < p.min_std <= p.max_std, "ppo.min_std", "needs 0 < min_std <= max_std"),
        (p.init_std > 0, "ppo.init_std", "must be > 0"),
        (0.0 <= p.noise_correlation < 1.0, "ppo.noise_correlation", "must be in [0, 1)"),
        (p.num_mini_batches >= 1, "ppo.num_mini_batches", "must be >= 1"),
        (p.num_mini_batches <= cfg.env.num_envs * cfg.num_steps_per_env, "ppo.num_mini_batches",
         "more minibatches than samples per iteration"),
        (p.num_learning_epochs >= 1, "ppo.num_learning_epochs", "must be >= 1"),
        (p.schedule in ("adaptive", "fixed"), "ppo.schedule", "must be 'adaptive' or 'fixed'"),
        (0.0 <= p.style_share < 1.0, "ppo.style_share", "must be in [0, 1) (0: one critic)"),
        (p.critic_learning_rate >= 0, "ppo.critic_learning_rate", "must be >= 0 (0 = ppo.learning_rate)"),
        (p.critic_learning_rate == 0 or p.schedule == "fixed", "ppo.critic_learning_rate",
         "needs ppo.schedule=fixed (the adaptive schedule sets one rate for both)"),
        (cfg.device in ("cpu", "cuda", "auto") or cfg.device.startswith("cuda:"), "device",
         "must be cpu, cuda, cuda:N or auto"),
        (cfg.torch_threads >= 0, "torch_threads", "must be >= 0"),
    ]
    for ok, where, what in checks:
        if not ok:
            raise UserError(f"{what}, got {_get(cfg, where)!r}", where)
    return cfg


def _get(cfg: object, dotted: str) -> object:
    for part in dotted.split("."):
        cfg = getattr(cfg, part)
    return cfg


# How an actor without the clone explores: a clone's small std and actor rate are set to fine-tune
# a clone of the clips; an actor that starts from random weights needs a wider search, larger
# steps and more iterations to find the nail at all (the figures: docs/EXPERIMENTS.md).
SCRATCH_INIT_STD = 0.5
SCRATCH_LEARNING_RATE = 5e-4
SCRATCH_ITERATIONS = 1100


def rl_noamp(cfg: TrainConfig) -> TrainConfig:
    """The RL-noAMP baseline of recipe ``cfg``: the same RL setup without the human motion prior
    (SPEC 8), so a copy with every way the clips reach the policy removed.

    That is the style reward (``style_weight = 0``) and, where the recipe has them, the warm-start
    clone of the clips and its anchor (``bc.steps``, ``bc.anchor_steps``) and the reference starts
    (``env.start_pose_fraction``). Where the clone goes, the actor starts from random weights and
    explores as a fresh PPO learner (``SCRATCH_INIT_STD``, ``SCRATCH_LEARNING_RATE``) for at least
    ``SCRATCH_ITERATIONS``. Environment, rewards, networks and critic stay the same.
    """
    out = copy.deepcopy(cfg)
    out.style_weight, out.bc.anchor_steps, out.env.start_pose_fraction = 0.0, 0, 0.0
    if cfg.bc.steps > 0:
        out.bc.steps, out.ppo.init_std, out.ppo.learning_rate = 0, SCRATCH_INIT_STD, SCRATCH_LEARNING_RATE
        out.num_iterations = max(cfg.num_iterations, SCRATCH_ITERATIONS)
    return out

