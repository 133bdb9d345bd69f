"""The 50 Hz control loop: state -> observation -> ONNX policy -> action map -> safety -> robot.

One :func:`run_episode` call plays one strike. It measures its own timing (period jitter, how
late each period starts, deadline misses: a command sent after its period ended) and records a
trace of every period. Between periods it sleeps on the robot's state socket, so the watchdog
sees a stale robot the moment the last state is ``stale_after`` old, not at the next period.
"""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass, field

import numpy as np

from hmamp.deploy.robot import Robot, RobotError
from hmamp.deploy.safety import SafetyLayer
from hmamp.deploy.watchdog import Watchdog

HOLD_PERIODS = 5  # periods the arm is held at rest after a stop before the episode ends
RESYNC_LATE = 0.25  # of a period: a later start restarts the schedule from it
SEND_SLACK = 0.1  # of a period: how much sooner than a period after the last a command may leave
REALTIME_PRIORITY = 20  # SCHED_FIFO priority asked for by --realtime (1-99)


def request_realtime(priority: int = REALTIME_PRIORITY) -> str:
    """Ask Linux for SCHED_FIFO at ``priority`` for this process; returns what was granted."""
    import os

    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return f"SCHED_FIFO {priority}"
    except (AttributeError, OSError) as e:
        return f"normal scheduling (SCHED_FIFO refused: {e})"


@dataclass
class Operator:
    """The operator's stop: Ctrl-C (SIGINT) or SIGTERM during the loop sets ``stop_requested``."""

    stop_requested: bool = False

    def __enter__(self):
        self._old = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def _handler(self, signum, frame) -> None:
        self.stop_requested = True

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


@dataclass
class Episode:
    """What one strike did: the trace (one row per period) and the loop's own timing."""

    trace: dict[str, list] = field(default_factory=dict)
    events: list[dict] = field(default_factory=list)
    stop_reason: str | None = None
    stop_time: float | None = None  # monotonic s when the stop engaged
    periods: list[float] = field(default_factory=list)  # s between period starts
    lateness: list[float] = field(default_factory=list)  # s each period started after its schedule
    deadline_misses: int = 0
    knocked: bool = False

    def add(self, **row) -> None:
        for k, v in row.items():
            self.trace.setdefault(k, []).append(np.round(np.asarray(v, float), 6).tolist() if np.ndim(v) else v)


def run_episode(robot: Robot, policy, action_map, safety: SafetyLayer, observer, nail: np.ndarray, watchdog: Watchdog,
                episode_steps: int, knock_force: float = 20.0, dry_run: bool = False, operator: Operator | None = None,
                first_state_timeout: float = 2.0, observe: str = "reference") -> Episode:
    """Play one strike on ``robot``; always ends with the arm commanded to rest (unless the link died).

    ``observe``: the joint angles and velocities the policy sees: the ``"reference"`` the safety
    layer last let out (what the arm is commanded to follow; free of the robot's 1-3 periods of
    latency, blind to disturbances, which the tracking-error watchdog then has to catch), or the
    ``"measured"`` joints. On the perturbed sim robot the reference knocked in 50 of 50 trials,
    the measured joints in 44 of 50 (misses beside the nail at 40-60 ms latency). A dry run
    always observes the reference. ``knock_force``: N on the nail that ends the strike.
    """
    if observe not in ("measured", "reference"):
        raise ValueError(f"observe must be 'measured' or 'reference', got {observe!r}")
    loop = _Strike(robot, policy, action_map, safety, observer, nail, watchdog, dry_run, operator, observe,
                   episode_steps, knock_force)
    loop.begin(first_state_timeout)
    while True:
        state = loop.wait_for_period()
        start, late = loop.start_period(state)
        action, q_des = loop.decide(state)
        cmd = loop.command(q_des, start)
        sent = loop.send(cmd)
        force = loop.record(state, start, late, sent, action, q_des, cmd)
        if loop.end_period(force, sent, start, late):
            return loop.ep


class _Strike:
    """What :func:`run_episode` carries from one period to the next, one method per stage of a period."""

    def __init__(self, robot: Robot, policy, action_map, safety: SafetyLayer, observer, nail: np.ndarray,
                 watchdog: Watchdog, dry_run: bool, operator: Operator | None, observe: str, episode_steps: int,
                 knock_force: float):
        self.robot, self.policy, self.action_map, self.safety = robot, policy, action_map, safety
        self.observer, self.nail, self.watchdog, self.dt = observer, nail, watchdog, watchdog.dt
        self.dry_run, self.operator, self.observe = dry_run, operator, observe
        self.episode_steps, self.knock_force = episode_steps, knock_force
        self.ep = Episode()
        self.prev_action = np.zeros(policy.action_dim, np.float32)
        self.step, self.held, self.last_start, self.last_sent = 0, 0, None, None

    def begin(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for the robot's first state; the safety layer starts from it."""
        t_end = time.monotonic() + timeout
        state = self.robot.read_state()
        while state is None and time.monotonic() < t_end:
            self.robot.wait(t_end)
            state = self.robot.read_state()
        if state is None:
            raise RobotError("no state from the robot")
        self.safety.enable(state.q, state.qd)
        self.t0 = self.next_tick = time.monotonic()

    def stop(self, reason: str, now: float) -> None:
        if not self.safety.stopping:
            self.safety.stop(reason)
            self.ep.stop_reason, self.ep.stop_time = reason, now
            self.ep.events.append({"t": round(now - self.t0, 6), "step": self.step, "kind": "stop", "detail": reason})

    def wait_for_period(self):
        """Sleep until the period starts, watching for a stale robot meanwhile; the latest state."""
        while True:
            now = time.monotonic()
            state = self.robot.read_state()
            why = self.watchdog.state(state, now)
            if why and not self.safety.stopping:
                self.stop(why, now)
                return state
            if now >= self.next_tick:
                return state
            stale_at = state.stamp + self.watchdog.stale_after + 1e-4 if state is not None else self.next_tick
            self.robot.wait(min(self.next_tick, stale_at))

    def start_period(self, state) -> tuple[float, float]:
        """The period's start (monotonic s) and how late it is (s); the lateness, operator and
        tracking-error checks."""
        start = time.monotonic()
        late = start - self.next_tick
        if self.last_start is not None:
            self.ep.periods.append(start - self.last_start)
        self.ep.lateness.append(max(0.0, late))
        self.last_start = start
        why = self.watchdog.lateness(late)
        if why:
            self.stop(why, start)
        if self.operator is not None and self.operator.stop_requested:
            self.stop("operator stop", start)
        fresh = state is not None and self.watchdog.state(state, start) is None
        if fresh and not self.dry_run and not self.safety.stopping:
            why = self.watchdog.tracking(state.q, self.safety.q)
            if why:
                self.stop(why, start)
        return start, late

    def decide(self, state) -> tuple[np.ndarray, np.ndarray | None]:
        """The policy's action and the joint set point (rad) it maps to; NaN and None once stopping."""
        action = np.full(self.policy.action_dim, np.nan)
        if self.safety.stopping:
            return action, None
        # dry run: nothing is sent, so observe the commanded reference as if the arm followed it
        reference = self.dry_run or self.observe == "reference"
        q_obs, qd_obs = (self.safety.q, self.safety.v) if reference else (state.q, state.qd)
        action = self.policy.act(self.observer(q_obs, qd_obs, self.nail, self.prev_action, self.step))
        why = self.watchdog.action(action)
        if why:
            self.stop(why, time.monotonic())
            return action, None
        q_des, _ = self.action_map.step(action, self.safety.q, self.safety.v)
        self.prev_action = action.astype(np.float32)
        return action, q_des

    def command(self, q_des: np.ndarray | None, start: float):
        """The safety layer's command toward ``q_des`` (None: brake to rest); its events into the trace."""
        if self.last_sent is not None and not self.dry_run:
            # past its period the robot has been braking along the last command: start from there
            self.safety.coast(time.monotonic() - self.last_sent - self.dt)
        cmd = self.safety.filter(q_des)
        for kind, detail in self.safety.events:
            if kind != "stop":
                self.ep.events.append({"t": round(start - self.t0, 6), "step": self.step, "kind": kind, "detail": detail})
        self.safety.events.clear()
        return cmd

    def send(self, cmd) -> float:
        """Send ``cmd`` (not on a dry run), never two within a period; the monotonic s it left."""
        if not self.dry_run:
            early = self.last_sent + (1.0 - SEND_SLACK) * self.dt - time.monotonic() if self.last_sent is not None else 0.0
            if early > 0:  # never two commands within a period (after a stall)
                time.sleep(early)
            try:
                self.robot.send(cmd.q, cmd.v)
            except RobotError as e:
                self.stop(f"robot link lost: {e}", time.monotonic())
            self.last_sent = time.monotonic()
        sent = time.monotonic()
        if sent > self.next_tick + self.dt:
            self.ep.deadline_misses += 1
        return sent

    def record(self, state, start: float, late: float, sent: float, action, q_des, cmd) -> float:
        """One row of the trace; the force on the nail (N, NaN without a state)."""
        nan7 = np.full(7, np.nan)
        force = float(state.force) if state is not None else float("nan")
        self.ep.add(t=round(start - self.t0, 6), late=late, age=(start - state.stamp) if state is not None else float("nan"),
                    q=state.q if state is not None else nan7, qd=state.qd if state is not None else nan7,
                    action=action, q_des=q_des if q_des is not None else nan7, q_cmd=cmd.q, v_cmd=cmd.v,
                    braking=int(cmd.braking), blend=cmd.blend, force=force, compute_ms=(sent - start) * 1e3)
        return force

    def end_period(self, force: float, sent: float, start: float, late: float) -> bool:
        """A knock or the time up stops the strike; True once the arm has been held at rest."""
        self.step += 1
        if not self.safety.stopping:
            if np.isfinite(force) and force >= self.knock_force:
                self.ep.knocked = True
                self.stop("knock: end of the strike", sent)
            elif self.step >= self.episode_steps:
                self.stop("episode time up", sent)
        if self.safety.stopping and self.safety.at_rest:
            self.held += 1
            if self.held > HOLD_PERIODS:
                return True
        # a period that started late by more than RESYNC_LATE starts the schedule afresh: catching
        # up would send two commands a few ms apart, and the robot's set point would jump ahead
        # by the period the second one skips (the robot brakes on along the last command meanwhile)
        self.next_tick = start + self.dt if late > RESYNC_LATE * self.dt else self.next_tick + self.dt
        return False


def timing_summary(periods, lateness, dt: float, misses: int) -> dict:
    """Period jitter ``|period - dt|`` and start lateness, ms: p50 / p99 / max; deadline misses."""
    p = np.abs(np.asarray(periods, float) - dt) * 1e3
    late = np.asarray(lateness, float) * 1e3
    q = lambda a, x: float(np.percentile(a, x)) if a.size else float("nan")  # noqa: E731
    return {"periods": int(p.size), "jitter_ms_p50": q(p, 50), "jitter_ms_p99": q(p, 99), "jitter_ms_max": float(p.max()) if p.size else float("nan"),
            "late_ms_p50": q(late, 50), "late_ms_p99": q(late, 99), "late_ms_max": float(late.max()) if late.size else float("nan"),
            "deadline_misses": int(misses)}
