"""``EnvConfig``: the environment's settings (SI units), saved with every run, and their check."""

from __future__ import annotations

from dataclasses import dataclass

from hmamp.errors import UserError


ARMS = ("gen3", "unlimited")  # EnvConfig.arm


@dataclass
class EnvConfig:
    """Environment settings (SI units). Saved with every training run.

    Attributes:
        task: the task (:data:`hmamp.tasks.TASKS`, ``--task``): "hammer" (the nail in a block on
            the table) or "wall-nail" (a nail in a vertical board).
        num_envs: environments stepped together.
        episode_steps: control steps per episode at most (152 = 3 s).
        control_dt: s, the policy's period (50 Hz).
        timestep: s, physics substep (contact figures depend on it).
        gains: "tracking" (stiff, well damped, the default) or "paper" (the authors' soft gains).
        arm: "gen3" (the real arm: Kinova's joint speed, acceleration and torque limits, 39/9
            N*m) or "unlimited" (the authors' simulated arm, their ``kinova_hammer_isaacsim.xml``:
            no speed or acceleration limits, joint torques up to their actuator gears, 100/80/70/20
            N*m; :data:`hmamp.sim.gen3.UNLIMITED_TORQUE`).
        randomize: friction of hammer head and nail, PD gain scale, per episode.
        friction_range: the friction range.
        gain_scale_range: the PD gain scale range.
        obs_noise: uniform observation noise.
        noise_pos: m, +- on Cartesian positions.
        noise_joint: rad, +- on joint positions.
        nail_x: m, the nail region in the robot base frame.
        nail_y: m.
        action_mode: "absolute": q_des = default + action_scale * a (SPEC 5). "cartesian":
            a (N, 6) is the head's velocity (head_speed m/s per unit, world frame) and the
            hammer's angular velocity (turn_rate rad/s per unit), turned into joint velocities
            of the reference by :mod:`hmamp.sim.task_space`: a straight strike is one action.
        action_scale: rad per unit action, absolute mode.
        head_speed: m/s per unit action, cartesian mode.
        turn_rate: rad/s per unit action, cartesian mode.
        null_gain: 1/s, cartesian mode: the arm's posture drifts back toward home.
        action_clip: actions are clipped to +- this.
        knock_force: N, peak head-nail force over the substeps that knocks (starts a blow).
        max_blows: the episode ends once this many blows are over (1: at the end of the first
            blow, the metrics' blow; 0: only at the time limit or a failure, so that a policy
            that strikes early loses no per-step reward and repeated blows, as a person drives
            a nail, are a cycle that starts where the human clips start, at the strike point).
        clear_height: m; after a blow, the next one counts only once the head has lifted this
            high above the nail head.
        w_force: weight of the force term min(F / force_scale, 1).
        force_scale: N, F_d.
        force_budget_steps: a time budget for the strike: a knock at step t <= budget is paid
            reward_gamma**-t, so that to a return discounted by that gamma a knock anywhere
            inside the budget is worth the same and the backswing costs nothing (SPEC 3).
            0 turns it off. :meth:`HammerEnv.knock_budget` is the one place it is computed.
        strike_after_steps: the task is a blow on the beat, not at once: a knock before this
            control step (0-based) is a failure (the episode ends, no force term). 0 turns it off.
        reward_gamma: the learner's discount, for the budget; the trainer sets it to PPO's.
        w_distance: weight of r_d = 1 - tanh(d).
        w_aim: weight of the aim term 1 - tanh(d_xy / aim_scale), d_xy the head's horizontal
            distance from the nail head: sharp where r_d is flat, so that the head held above the
            nail is paid for being over it (a descent from there lands on the nail, not the block).
        aim_scale: m, the aim term's width (the face's half width plus the nail's radius is 20.5 mm).
        start_pose_fraction: reference state initialisation: this fraction of episodes starts
            in a pose of the table given to :meth:`HammerEnv.set_start_poses`
            (:func:`hmamp.tasks.hammer.start_poses.motion_start_poses` makes it from the clips).
        start_pose_velocity: ... and moving, with the table's joint velocities (scaled down as a
            whole to the speed limits): starts in mid-swing.
        start_pose_pitch: the hammer's pitch in those poses: "clip" as the reference holds it,
            "level" face down (only the head's place from the reference).
        threads: MuJoCo threads (0: one per CPU core), CPU backend.
        backend: the physics: "cpu" (MuJoCo, per-env models, ``mujoco.rollout``) or "warp"
            (MuJoCo Warp, all envs as worlds of one model on Warp's preferred device, a GPU
            where there is one; :mod:`hmamp.sim.warp_backend`).
    """

    task: str = "hammer"
    num_envs: int = 64
    episode_steps: int = 152
    control_dt: float = 0.02
    timestep: float = 0.002
    gains: str = "tracking"
    arm: str = "gen3"
    randomize: bool = True
    friction_range: tuple[float, float] = (0.5, 1.25)
    gain_scale_range: tuple[float, float] = (0.9, 1.1)
    obs_noise: bool = True
    noise_pos: float = 0.01
    noise_joint: float = 0.02
    nail_x: tuple[float, float] = (0.45, 0.75)
    nail_y: tuple[float, float] = (-0.2, 0.2)
    action_mode: str = "absolute"
    action_scale: float = 0.5
    head_speed: float = 1.0
    turn_rate: float = 2.0
    null_gain: float = 1.0
    action_clip: float = 10.0
    knock_force: float = 20.0
    max_blows: int = 1
    clear_height: float = 0.05
    w_force: float = 1e5
    force_scale: float = 100.0
    force_budget_steps: int = 0
    strike_after_steps: int = 0
    reward_gamma: float = 0.99
    w_distance: float = 1.0
    w_aim: float = 0.0
    aim_scale: float = 0.02
    start_pose_fraction: float = 0.0
    start_pose_velocity: bool = False
    start_pose_pitch: str = "clip"
    threads: int = 0
    backend: str = "cpu"


def check_config(cfg: EnvConfig) -> EnvConfig:
    """Refuse settings the env cannot run, with a one-line error naming the field."""
    nsub = cfg.control_dt / cfg.timestep if cfg.timestep > 0 else 0.0
    checks = [
        (cfg.num_envs >= 1, "env.num_envs", "must be >= 1"),
        (cfg.episode_steps >= 1, "env.episode_steps", "must be >= 1"),
        (cfg.timestep > 0 and abs(nsub - round(nsub)) <= 1e-6 and round(nsub) >= 1, "env.control_dt",
         f"must be a whole multiple of env.timestep ({cfg.timestep})"),
        (cfg.gains in ("tracking", "paper"), "env.gains", "must be 'tracking' or 'paper'"),
        (cfg.arm in ARMS, "env.arm", f"must be one of {', '.join(ARMS)}"),
        (cfg.action_mode in ("absolute", "cartesian"), "env.action_mode", "must be 'absolute' or 'cartesian'"),
        (cfg.head_speed > 0 and cfg.turn_rate > 0, "env.head_speed", "head_speed and turn_rate must be > 0"),
        (cfg.aim_scale > 0, "env.aim_scale", "must be > 0 (m)"),
        (cfg.null_gain >= 0, "env.null_gain", "must be >= 0 (1/s)"),
        (cfg.force_budget_steps >= 0, "env.force_budget_steps", "must be >= 0"),
        (cfg.strike_after_steps >= 0, "env.strike_after_steps", "must be >= 0"),
        (cfg.max_blows >= 0, "env.max_blows", "must be >= 0 (0 = until the time limit)"),
        (cfg.clear_height >= 0, "env.clear_height", "must be >= 0 (m)"),
        (0.0 <= cfg.start_pose_fraction <= 1.0, "env.start_pose_fraction", "must be in [0, 1]"),
        (cfg.start_pose_pitch in ("clip", "level"), "env.start_pose_pitch", "must be 'clip' or 'level'"),
        (cfg.threads >= 0, "env.threads", "must be >= 0"),
        (cfg.backend in ("cpu", "warp"), "env.backend", "must be 'cpu' or 'warp'"),
    ]
    for ok, where, what in checks:
        if not ok:
            raise UserError(f"{what}, got {getattr(cfg, where.split('.')[1])!r}", where)
    return cfg


def speed_limited(cfg: EnvConfig) -> bool:
    """Whether the arm of ``cfg`` is held to the Gen3's joint speed and acceleration limits."""
    return cfg.arm == "gen3"
