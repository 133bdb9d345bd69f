"""The safety layer: every joint command passes through :meth:`SafetyLayer.filter` on its way out.

It owns the commanded reference ``(q, v)`` (rad, rad/s, (7,) each). Each control period it
turns the policy's wish ``q_des`` into the next command ``(q + v' dt, v')`` with:

* ``|v'| <= v_max`` and ``|v' - v| <= a_max * dt`` (Kinova's velocity and acceleration figures),
  so the command is continuous within the acceleration limit;
* a *braking look-ahead*: the command is let out only if the controlled stop that would start
  from it (every joint decelerating in proportion, at most ``a_max``, along a straight line in
  joint space) stays inside the joint ranges and the head workspace and under the speed cap
  near the table at every control period until rest. The stop from a let-out command is then
  always a safe option, and the layer falls back to it (one braking step) when no blend of the
  wish passes. Braking from a braking state is the tail of the same stop, so it stays safe;
* a torque estimate ``tau = M(q) dv/dt + bias(q, v)`` by MuJoCo inverse dynamics of the scene
  (gravity included, contacts excluded) within ``tau_max``.

:meth:`stop` (watchdog, operator, end of episode) makes every later call return the next
braking step, down to rest, then hold. Nothing moves before :meth:`enable`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from hmamp.deploy.limits import SafetyLimits

BODY_SITES = ("kp_elbow", "kp_wrist", "grasp", "ee")
BLENDS = (1.0, 0.5, 0.25, 0.0)  # fractions of the wished velocity change tried, in order
TOL = 1e-9


@dataclass
class Command:
    """One joint command: reach ``q`` (rad) at ``v`` (rad/s) by the end of the control period."""

    q: np.ndarray
    v: np.ndarray
    braking: bool  # the layer overrode the wish with a braking step
    blend: float  # fraction of the wished velocity change let through (0 when braking)


class SafetyLayer:
    """Limits every command; see the module docstring. ``model`` is the scene (MjModel)."""

    def __init__(self, limits: SafetyLimits, model: mujoco.MjModel) -> None:
        self.limits = limits
        self.model = model
        self.data = mujoco.MjData(model)
        self.inv_model = copy.copy(model)
        self.inv_model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.inv_data = mujoco.MjData(self.inv_model)
        self._head = model.site("head").id
        self._body = [model.site(s).id for s in BODY_SITES]
        self._jacp = np.zeros((3, model.nv))
        self.q = np.zeros(7)
        self.v = np.zeros(7)
        self.enabled = False
        self.stop_reason: str | None = None
        self.events: list[tuple[str, str]] = []  # (kind, detail), drained by the loop

    # -- state ------------------------------------------------------------------------------
    @property
    def stopping(self) -> bool:
        return self.stop_reason is not None

    @property
    def at_rest(self) -> bool:
        return not np.any(self.v)

    def enable(self, q: np.ndarray, v: np.ndarray | None = None, v_rest: float = 0.05) -> None:
        """Start from the measured pose ``q`` at rest (``|v| <= v_rest`` rad/s); refuse a pose that
        is outside the limits (ValueError with the reason)."""
        q = np.asarray(q, np.float64).copy()
        v = np.zeros(7) if v is None else np.asarray(v, np.float64)
        if q.shape != (7,) or not np.isfinite(q).all() or not np.isfinite(v).all():
            raise ValueError("robot state is not 7 finite joint angles and velocities")
        if np.abs(v).max() > v_rest:
            raise ValueError(f"the arm is moving ({np.abs(v).max():.3f} rad/s): enable only at rest")
        why = self._pose_violation(q, np.zeros(7))
        if why:
            raise ValueError(f"start pose outside the safety limits: {why}")
        self.q, self.v = q, np.zeros(7)
        self.enabled, self.stop_reason = True, None

    def stop(self, reason: str) -> None:
        """Engage the controlled stop (first reason kept)."""
        if self.stop_reason is None:
            self.stop_reason = reason
            self.events.append(("stop", reason))

    def coast(self, seconds: float) -> None:
        """Follow the robot's own stop for ``seconds``: a robot whose last command's period is over
        brakes on along it (:func:`brake_step`, one period at a time; hmamp.deploy.sim_robot), so
        after a late period the next command starts where the arm is, not where it would be."""
        lim = self.limits
        while seconds > TOL and np.any(self.v):
            v_new = brake_step(self.v, lim.a_max, lim.dt)
            self.q = self.q + v_new * min(seconds, lim.dt)
            self.v = v_new
            seconds -= lim.dt

    # -- the filter ----------------------------------------------------------------------------
    def filter(self, q_des: np.ndarray | None) -> Command:
        """The next command toward ``q_des`` (7,) rad (None: no wish, hold or brake)."""
        lim = self.limits
        if not self.enabled:
            return Command(self.q.copy(), np.zeros(7), True, 0.0)
        if q_des is not None:
            q_des = np.asarray(q_des, np.float64)
            if q_des.shape != (7,) or not np.isfinite(q_des).all():
                self.stop("non-finite command from the policy")
        if self.stopping or q_des is None:
            return self._brake()
        with np.errstate(over="ignore", invalid="ignore"):
            wish = (q_des - self.q) / lim.dt
        wish = np.clip(np.nan_to_num(wish, nan=0.0), -lim.v_max, lim.v_max)
        wish = np.clip(wish, self.v - lim.a_max * lim.dt, self.v + lim.a_max * lim.dt)
        for s in BLENDS:
            v_new = self.v + s * (wish - self.v)
            why = self._violation(self.q, self.v, v_new)
            if why is None:
                return self._emit(v_new, False, s)
        self.events.append(("limit", why))
        return self._brake()

    def _brake(self) -> Command:
        v_new = brake_step(self.v, self.limits.a_max, self.limits.dt)
        tau = self.torque(self.q + v_new * self.limits.dt, v_new, (v_new - self.v) / self.limits.dt)
        if np.any(np.abs(tau) > self.limits.tau_max):
            self.events.append(("torque", f"estimate {np.abs(tau).max():.1f} N*m while braking"))
        return self._emit(v_new, True, 0.0)

    def _emit(self, v_new: np.ndarray, braking: bool, blend: float) -> Command:
        self.q = self.q + v_new * self.limits.dt
        self.v = v_new
        return Command(self.q.copy(), v_new.copy(), braking, blend)

    # -- checks ----------------------------------------------------------------------------
    def _violation(self, q: np.ndarray, v: np.ndarray, v_new: np.ndarray) -> str | None:
        """Why the command ``v_new`` from ``(q, v)`` may not leave, or None."""
        lim = self.limits
        if np.any(np.abs(v_new) > lim.v_max + TOL) or np.any(np.abs(v_new - v) > lim.a_max * lim.dt + TOL):
            return "velocity or acceleration"
        q_new = q + v_new * lim.dt
        tau = self.torque(q_new, v_new, (v_new - v) / lim.dt)
        if np.any(np.abs(tau) > lim.tau_max):
            j = int(np.argmax(np.abs(tau) / lim.tau_max))
            return f"torque estimate joint {j + 1} {tau[j]:.1f} N*m"
        for qq, vv in braking_path(q_new, v_new, lim.a_max, lim.dt):
            why = self._pose_violation(qq, vv)
            if why:
                return why
        return None

    def _pose_violation(self, q: np.ndarray, v: np.ndarray) -> str | None:
        """Why the pose ``q`` moving at ``v`` breaks a position or workspace limit, or None."""
        lim = self.limits
        if np.any(q < lim.q_lo - TOL) or np.any(q > lim.q_hi + TOL):
            j = int(np.argmax(np.maximum(lim.q_lo - q, q - lim.q_hi)))
            return f"joint {j + 1} range"
        head, body = self.points(q)
        if np.any(head < lim.box_lo) or np.any(head > lim.box_hi):
            return "head outside the workspace box"
        zone = np.hypot(body[:, 0] - lim.nail[0], body[:, 1] - lim.nail[1]) <= lim.strike_radius
        if np.any(body[:, 2] < np.where(zone, lim.strike_floor, lim.table_z + lim.body_clearance)):
            return "arm too close to the table"
        in_zone = np.hypot(*(head[:2] - lim.nail[:2])) <= lim.strike_radius
        if head[2] < (lim.strike_floor if in_zone else lim.table_z + lim.floor_clearance):
            return "head below the floor"
        if not in_zone and head[2] < lim.table_z + lim.slow_height and np.any(v):
            if self.head_speed(q, v) > lim.slow_speed:
                return "head too fast near the table"
        return None

    def points(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Head position (3,) and the other checked keypoints (k, 3), m, at ``q`` (forward kinematics)."""
        d = self.data
        d.qpos[:7] = q
        mujoco.mj_kinematics(self.model, d)
        return d.site_xpos[self._head].copy(), d.site_xpos[self._body].copy()

    def head_speed(self, q: np.ndarray, v: np.ndarray) -> float:
        """|J_head(q) v|, m/s (call after :meth:`points` at the same ``q``)."""
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_jacSite(self.model, self.data, self._jacp, None, self._head)
        return float(np.linalg.norm(self._jacp[:, :7] @ v))

    def torque(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Joint torques (7,) N*m the motors need for ``(q, v, a)``: inverse dynamics, gravity in."""
        d = self.inv_data
        d.qpos[:7], d.qvel[:7], d.qacc[:7] = q, v, a
        d.qvel[7:] = 0.0
        d.qacc[7:] = 0.0
        mujoco.mj_inverse(self.inv_model, d)
        return d.qfrc_inverse[:7].copy()


def brake_step(v: np.ndarray, a_max: np.ndarray, dt: float) -> np.ndarray:
    """One period of the controlled stop: all joints slow in proportion, none faster than ``a_max``,
    so the stop takes ``T = max |v|/a_max`` and runs along a straight line in joint space."""
    t_stop = float(np.max(np.abs(v) / a_max))
    if t_stop <= dt:
        return np.zeros_like(v)
    return v * (1.0 - dt / t_stop)


def braking_path(q: np.ndarray, v: np.ndarray, a_max: np.ndarray, dt: float):
    """``(q, v)`` now and at every control period of the controlled stop from it, down to rest."""
    yield q, v
    for _ in range(1000):
        if not np.any(v):
            return
        v = brake_step(v, a_max, dt)
        q = q + v * dt
        yield q, v
