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
    always observes the reference.
    """
    if observe not in ("measured", "reference"):
        raise ValueError(f"observe must be 'measured' or 'reference', got {observe!r}")
    dt = watchdog.dt
    ep = Episode()
    t_end = time.monotonic() + first_state_timeout
    state = robot.read_state()
    while state is None and time.monotonic() < t_end:
        robot.wait(t_end)
        state = robot.read_state()
    if state is None:
        raise RobotError("no state from the robot")
    safety.enable(state.q, state.qd)
    prev_action = np.zeros(policy.action_dim, np.float32)
    step, held, last_start, last_sent = 0, 0, None, None
    t0 = next_tick = time.monotonic()

    def stop(reason: str, now: float) -> None:
        if not safety.stopping:
            safety.stop(reason)
            ep.stop_reason, ep.stop_time = reason, now
            ep.events.append({"t": round(now - t0, 6), "step": step, "kind": "stop", "detail": reason})

    while True:
        # sleep until the period starts, watching for a stale robot meanwhile
        while True:
            now = time.monotonic()
            state = robot.read_state()
            why = watchdog.state(state, now)
            if why and not safety.stopping:
                stop(why, now)
                break
            if now >= next_tick:
                break
            robot.wait(next_tick if state is None else min(next_tick, state.stamp + watchdog.stale_after + 1e-4))
        start = time.monotonic()
        late = start - next_tick
        if last_start is not None:
            ep.periods.append(start - last_start)
        ep.lateness.append(max(0.0, late))
        last_start = start
        why = watchdog.lateness(late)
        if why:
            stop(why, start)
        if operator is not None and operator.stop_requested:
            stop("operator stop", start)
        fresh = state is not None and watchdog.state(state, start) is None
        q_meas = state.q if state is not None else np.full(7, np.nan)
        if fresh and not dry_run and not safety.stopping:
            why = watchdog.tracking(q_meas, safety.q)
            if why:
                stop(why, start)
        action = np.full(policy.action_dim, np.nan)
        q_des = None
        if not safety.stopping:
            # dry run: nothing is sent, so observe the commanded reference as if the arm followed it
            q_obs, qd_obs = (safety.q, safety.v) if dry_run or observe == "reference" else (state.q, state.qd)
            action = policy.act(observer(q_obs, qd_obs, nail, prev_action, step))
            why = watchdog.action(action)
            if why:
                stop(why, time.monotonic())
            else:
                q_des, _ = action_map.step(action, safety.q, safety.v)
                prev_action = action.astype(np.float32)
        if last_sent is not None and not dry_run:
            # past its period the robot has been braking along the last command: start from there
            safety.coast(time.monotonic() - last_sent - dt)
        cmd = safety.filter(q_des)
        for kind, detail in safety.events:
            if kind != "stop":
                ep.events.append({"t": round(start - t0, 6), "step": step, "kind": kind, "detail": detail})
        safety.events.clear()
        if not dry_run:
            early = last_sent + (1.0 - SEND_SLACK) * dt - time.monotonic() if last_sent is not None else 0.0
            if early > 0:  # never two commands within a period (after a stall)
                time.sleep(early)
            try:
                robot.send(cmd.q, cmd.v)
            except RobotError as e:
                stop(f"robot link lost: {e}", time.monotonic())
            last_sent = time.monotonic()
        sent = time.monotonic()
        if sent > next_tick + dt:
            ep.deadline_misses += 1
        force = float(state.force) if state is not None else float("nan")
        ep.add(t=round(start - t0, 6), late=late, age=(start - state.stamp) if state is not None else float("nan"),
               q=q_meas, qd=state.qd if state is not None else np.full(7, np.nan), action=action,
               q_des=q_des if q_des is not None else np.full(7, np.nan), q_cmd=cmd.q, v_cmd=cmd.v,
               braking=int(cmd.braking), blend=cmd.blend, force=force, compute_ms=(sent - start) * 1e3)
        step += 1
        if not safety.stopping:
            if np.isfinite(force) and force >= knock_force:
                ep.knocked = True
                stop("knock: end of the strike", sent)
            elif step >= episode_steps:
                stop("episode time up", sent)
        if safety.stopping and safety.at_rest:
            held += 1
            if held > HOLD_PERIODS:
                break
        # a period that started late by more than RESYNC_LATE starts the schedule afresh: catching
        # up would send two commands a few ms apart, and the robot's set point would jump ahead
        # by the period the second one skips (the robot brakes on along the last command meanwhile)
        next_tick = start + dt if late > RESYNC_LATE * dt else next_tick + dt
    return ep


def timing_summary(periods, lateness, dt: float, misses: int) -> dict:
    """Period jitter ``|period - dt|`` and start lateness, ms: p50 / p99 / max; deadline misses."""
    p = np.abs(np.asarray(periods, float) - dt) * 1e3
    late = np.asarray(lateness, float) * 1e3
    q = lambda a, x: float(np.percentile(a, x)) if a.size else float("nan")  # noqa: E731
    return {"periods": int(p.size), "jitter_ms_p50": q(p, 50), "jitter_ms_p99": q(p, 99), "jitter_ms_max": float(p.max()) if p.size else float("nan"),
            "late_ms_p50": q(late, 50), "late_ms_p99": q(late, 99), "late_ms_max": float(late.max()) if late.size else float("nan"),
            "deadline_misses": int(misses)}
