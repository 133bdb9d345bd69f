"""DPPCP, the direct path-planning control policy: a planned hammer-head path, no learning.

Per environment, at reset, the planner lays a Cartesian path for the hammer head (site
``head``, the striking face): a minimum-jerk straight segment from its start to a via point
straight out from the nail head along the nail's axis (above it, for a table nail: an approach
along the axis keeps the face off the nail's edge), a short pause, then a minimum-jerk stroke
aimed ``overshoot`` past the nail head so that the face is still moving when it meets the nail.
Differential inverse kinematics (damped least squares on ``mj_jacSite``, position and the full
orientation: the face as at the env's home pose, for a table nail turned into the strike plane;
nullspace pulled toward the home pose) turns the path into joint angles on a
private ``MjData``.  Each segment is timed as fast as the arm's joint speed limits allow (on the
``unlimited`` arm only its own minimum durations time it), and
the known delays of the environment's joint controller are planned out (:func:`joint_targets`).
The targets go out as actions (``HammerEnv.actions_for``, either joint mapping) through the same
``HammerEnv.step`` (same PD, torque and speed limits) as the learned policies.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hmamp.motion.features import level_surface
from hmamp.sim import gen3
from hmamp.sim.ik import joint_ranges, solve_pose


@dataclass
class DPPCPConfig:
    via_height: float = 0.10  # m out from the nail head along its axis (above it, on a table)
    overshoot: float = 0.05  # m past the nail head: where the stroke aims
    approach_speed: float = 0.35  # m/s mean head speed from the start to the via point, at most
    approach_time: float = 0.5  # s, at least
    pause: float = 0.1  # s at the via point, for the PD to catch up
    strike_time: float = 0.3  # s of the down-stroke, at least
    speed_margin: float = 0.95  # fraction of the joint speed limits the plan may use
    grid: int = 40  # IK waypoints per segment (the plan is retimed along them)
    ik_iters: int = 3  # damped-least-squares iterations per waypoint (warm-started)
    ik_damping: float = 1e-2  # lambda of (J J^T + lambda^2 I)^-1
    orientation_weight: float = 0.3  # m per rad: weight of the face-down error beside position
    nullspace_gain: float = 0.2  # 1/iteration: pull toward the home pose in the Jacobian's nullspace
    head_site: str = "head"


def minimum_jerk_phase(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk phase ``10 s^3 - 15 s^4 + 6 s^5`` of the normalised time ``s``, clipped to [0, 1]."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


@dataclass
class Segment:
    """A straight head segment ``p0 -> p1`` (m), solved by IK on a grid of path fractions."""

    p0: np.ndarray
    p1: np.ndarray
    q_grid: np.ndarray  # (grid, 7) rad at path fractions linspace(0, 1, grid)
    duration: float  # s, minimum-jerk timing along the segment

    def q_at(self, t: np.ndarray) -> np.ndarray:
        """Joint targets (len(t), 7) at times ``t`` (s) from the segment's start."""
        sigma = minimum_jerk_phase(np.asarray(t) / self.duration)
        grid = np.linspace(0.0, 1.0, len(self.q_grid))
        return np.stack([np.interp(sigma, grid, self.q_grid[:, j]) for j in range(self.q_grid.shape[1])], axis=1)

    def min_duration(self, speed_limit: np.ndarray) -> float:
        """Shortest minimum-jerk duration (s) whose joint speeds stay within ``speed_limit`` (rad/s).

        At path fraction sigma the joint speed is ``dq/dsigma * sigma'(tau) / T``; the bound takes
        the phase rate ``sigma'`` where each grid interval is crossed.
        """
        sigma = np.linspace(0.0, 1.0, len(self.q_grid))
        dq_dsigma = np.abs(np.diff(self.q_grid, axis=0)) / np.diff(sigma)[:, None]
        tau = np.linspace(0.0, 1.0, 2001)
        mid = 0.5 * (sigma[1:] + sigma[:-1])
        tau_mid = np.interp(mid, minimum_jerk_phase(tau), tau)
        rate = 30 * tau_mid**2 - 60 * tau_mid**3 + 30 * tau_mid**4  # d sigma / d tau
        return float(np.max(dq_dsigma * rate[:, None] / speed_limit))


def arm_dofs(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(dof addresses, qpos addresses) of the 7 arm joints: the joints the first 7 actuators drive."""
    if model.nu >= 7:
        joints = model.actuator_trnid[:7, 0]
    else:
        joints = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE][:7]
    return np.asarray([model.jnt_dofadr[j] for j in joints]), np.asarray([model.jnt_qposadr[j] for j in joints])


class DifferentialIK:
    """Damped-least-squares IK of the head site's position with its face held as at home."""

    def __init__(self, model: mujoco.MjModel, home_qpos: np.ndarray, cfg: DPPCPConfig) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.cfg = cfg
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, cfg.head_site)
        if self.site < 0:
            raise ValueError(f"model has no site {cfg.head_site!r}")
        self.dofs, self.qadr = arm_dofs(model)
        self.home = np.asarray(home_qpos, dtype=np.float64)
        if model.nu >= 7:
            self.lo, self.hi = joint_ranges(model, model.actuator_trnid[:7, 0])
        else:
            self.lo, self.hi = np.full(7, -np.inf), np.full(7, np.inf)
        self.set_q(self.home)
        self.home_rot = self.data.site_xmat[self.site].reshape(3, 3).copy()  # as the face is at home

    def set_q(self, q: np.ndarray) -> None:
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)

    def head(self) -> np.ndarray:
        return self.data.site_xpos[self.site].copy()

    def solve(self, q: np.ndarray, goal: np.ndarray, yaw: float) -> np.ndarray:
        """Joint angles (7,) near ``q`` that put the head at ``goal`` (m), oriented as at home
        turned by ``yaw`` (rad) about z: the face stays down and the hammer swings in the strike
        plane. Fixing the spin about the face normal too keeps the solution off the wrist
        singularity (joints 5 and 7 aligned), where a free spin makes joints 1, 5, 7 race."""
        cfg = self.cfg
        c, s = np.cos(yaw), np.sin(yaw)
        want = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ self.home_rot
        return solve_pose(self.model, self.data, self.site, q, goal, want, qadr=self.qadr, dofs=self.dofs,
                          iters=cfg.ik_iters, orientation_weight=cfg.orientation_weight, damping=cfg.ik_damping**2,
                          lo=self.lo, hi=self.hi, home=self.home, null_gain=cfg.nullspace_gain)

    def segment(self, q0: np.ndarray, p0: np.ndarray, p1: np.ndarray, yaw0: float, yaw1: float) -> np.ndarray:
        """Joint angles ``(grid, 7)`` along the straight head segment ``p0 -> p1`` (yaw blended
        ``yaw0 -> yaw1``), each solve warm-started from the previous one."""
        q = np.array(q0, dtype=np.float64)
        out = np.empty((self.cfg.grid, 7))
        for k, f in enumerate(np.linspace(0.0, 1.0, self.cfg.grid)):
            q = self.solve(q, p0 + f * (p1 - p0), yaw0 + f * (yaw1 - yaw0))
            out[k] = q
        return out

    def face_normal(self) -> np.ndarray:
        """The striking face's outward normal in the world (the hammer frame's -z)."""
        return -self.data.site_xmat[self.site].reshape(3, 3)[:, 2]


def plan(ik: DifferentialIK, target: np.ndarray, cfg: DPPCPConfig, speed_limit: np.ndarray,
         axis=(0.0, 0.0, 1.0)) -> list[Segment]:
    """The two segments start -> via -> strike for a nail head at ``target`` (m) whose outward
    axis is ``axis`` (unit), timed within the limits."""
    ik.set_q(ik.home)
    start = ik.head()  # every episode starts at the home pose
    axis = np.asarray(axis, dtype=np.float64)
    via = np.asarray(target, dtype=np.float64) + cfg.via_height * axis
    end = np.asarray(target, dtype=np.float64) - cfg.overshoot * axis
    # a table nail's strike plane turns through the base axis toward it; a wall's stays put
    yaw = float(np.arctan2(target[1], target[0])) if level_surface(axis) else 0.0
    q_app = ik.segment(ik.home, start, via, 0.0, yaw)
    q_hit = ik.segment(q_app[-1], via, end, yaw, yaw)
    lim = cfg.speed_margin * np.asarray(speed_limit, dtype=np.float64)
    approach = Segment(start, via, q_app, 0.0)
    strike = Segment(via, end, q_hit, 0.0)
    approach.duration = max(cfg.approach_time, np.linalg.norm(via - start) / cfg.approach_speed, approach.min_duration(lim))
    strike.duration = max(cfg.strike_time, strike.min_duration(lim))
    return [approach, strike]


def joint_schedule(segments: list[Segment], pause: float, t: np.ndarray) -> np.ndarray:
    """Planned joint angles ``(len(t), 7)`` at times ``t`` (s): approach, pause, strike, hold."""
    approach, strike = segments
    t = np.asarray(t, dtype=np.float64)
    q = approach.q_at(t)
    later = t > approach.duration + pause
    q[later] = strike.q_at(t[later] - approach.duration - pause)
    return q


def joint_targets(segments: list[Segment], pause: float, dt: float, steps: int, lag: np.ndarray,
                  acceleration_limit: np.ndarray = gen3.ACCELERATION_LIMIT) -> np.ndarray:
    """The joint targets ``(steps, 7)`` to send so that the joints follow the plan.

    Two known delays of the environment's controller are undone (its control law, not a model
    fit): the servo trails its set point by ``lag`` s (``kd/kp``), so the set point is planned
    ``lag`` ahead; and the set point's rate limiter moves toward each target at no more than
    ``sqrt(2 a_max |q_target - q_ref|)`` (to be able to stop there), so a target for speed ``v``
    is placed ``max(v dt, v^2 / (2 a_max))`` ahead of the set point (``v dt`` where the arm has
    no limit, ``acceleration_limit`` inf).
    """
    t = np.arange(steps + 1) * dt
    ref = np.stack([joint_schedule(segments, pause, t + lag[j])[:, j] for j in range(7)], axis=1)
    v = np.diff(ref, axis=0) / dt
    lead = np.maximum(np.abs(v) * dt, v**2 / (2.0 * acceleration_limit))
    return ref[:-1] + np.sign(v) * lead


def servo_lag(model: mujoco.MjModel) -> np.ndarray:
    """Per arm joint, the lag ``kd / kp`` (s) of the PD servo ``kp (q_ref - q) - kd qd``.

    Following a set point moving at speed v, such a servo trails it by ``kd v / kp``, i.e. by
    ``kd / kp`` seconds. The joints' lags differ, so without compensation they bend the straight
    down-stroke and the face lands on the nail's edge ~2 cm off.
    """
    kp = -model.actuator_biasprm[:7, 1]
    kd = -model.actuator_biasprm[:7, 2]
    return np.where(kp > 0, kd / np.where(kp > 0, kp, 1.0), 0.0)


class DPPCPController:
    """The DPPCP baseline as a controller: ``reset(env)`` plans, ``act(obs, env)`` tracks the plan."""

    def __init__(self, cfg: DPPCPConfig | None = None) -> None:
        self.cfg = cfg or DPPCPConfig()
        self._ik: DifferentialIK | None = None
        self.q_plan: np.ndarray | None = None  # (N, steps, 7) rad
        self.strike_start: np.ndarray | None = None  # (N,) s from the episode start
        self.step_count: np.ndarray | None = None

    def reset(self, env, env_ids: np.ndarray | None = None) -> None:
        """Plan for every env (or ``env_ids``) from its nail target; call after ``env.reset``."""
        if self._ik is None or self._ik.model is not env.model:
            self._ik = DifferentialIK(env.model, env.default_qpos, self.cfg)
            self._lag = servo_lag(env.model)
        n = env.num_envs
        steps = int(env.cfg.episode_steps)
        if self.q_plan is None or self.q_plan.shape[:2] != (n, steps):
            self.q_plan = np.zeros((n, steps, 7))
            self.strike_start = np.zeros(n)
            self.step_count = np.zeros(n, dtype=np.int64)
        ids = np.arange(n) if env_ids is None else np.asarray(env_ids)
        targets = env.targets()
        speed, accel = (gen3.VELOCITY_LIMIT, gen3.ACCELERATION_LIMIT) if env.limited else (np.full(7, np.inf),) * 2
        for i in ids:
            segments = plan(self._ik, targets[i], self.cfg, speed, env.target_axis)
            self.q_plan[i] = joint_targets(segments, self.cfg.pause, env.cfg.control_dt, steps, self._lag, accel)
            self.strike_start[i] = segments[0].duration + self.cfg.pause
            self.step_count[i] = 0

    def act(self, obs: np.ndarray, env) -> np.ndarray:
        """Actions (N, 7): the planned joint targets of this step (``HammerEnv.actions_for``)."""
        k = np.minimum(self.step_count, self.q_plan.shape[1] - 1)
        q = self.q_plan[np.arange(len(k)), k]
        self.step_count += 1
        return env.actions_for(q)
