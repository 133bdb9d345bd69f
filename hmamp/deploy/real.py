"""``hmamp deploy --robot kortex``: one strike on a Kinova Gen3 (UNTESTED ON A REAL ARM).

Order: connect, refuse a policy whose joint order or limits disagree with the arm's, refuse to
start away from the home pose, show the limits, wait for the operator to type ``enable``, play
one strike through the safety layer (Ctrl-C is the operator stop), stop the arm, write the trace.
"""

from __future__ import annotations

import json
import time

import numpy as np

from hmamp.deploy.actions import ActionMap
from hmamp.deploy.kortex import KortexRobot
from hmamp.deploy.limits import SafetyLimits
from hmamp.deploy.loop import Operator, request_realtime, run_episode, timing_summary
from hmamp.deploy.robot import RobotError, check_compatible
from hmamp.deploy.safety import SafetyLayer
from hmamp.deploy.watchdog import Watchdog
from hmamp.errors import UserError
from hmamp.fileio import write_json
from hmamp.sim.observation import EncoderObservation
from hmamp.tasks.hammer.scene import load_model

HOME_TOLERANCE = 0.05  # rad: the strike starts from the home pose the policy was trained from


def deploy_kortex(args, policy, api=None, prompt=input, out=print) -> int:
    meta = policy.meta
    ctl = meta["control"]
    dt = float(ctl["dt_s"])
    limits = SafetyLimits.from_sidecar(meta, args.nail, velocity_fraction=args.speed_fraction)
    home = np.asarray(meta["home_qpos"], float)
    try:
        robot = KortexRobot(args.ip or "192.168.1.10", args.username, args.password, api=api, home=home,
                            v_max=limits.v_max, a_max=limits.a_max, dt=dt)
    except RobotError as e:
        raise UserError(str(e), "--ip") from None
    try:
        check_compatible(meta, robot.info())
        model = load_model()
        safety = SafetyLayer(limits, model)
        watchdog = Watchdog(dt, check_tracking=not args.dry_run)
        deadline = time.monotonic() + 2.0
        state = robot.read_state()
        while state is None and time.monotonic() < deadline:
            robot.wait(deadline)
            state = robot.read_state()
        if state is None:
            raise UserError("no feedback from the arm (BaseCyclic on UDP 10001)", args.ip or "192.168.1.10")
        off = float(np.abs(state.q - home).max())
        if off > HOME_TOLERANCE:
            raise UserError(f"the arm is {off:.3f} rad from the home pose {np.round(home, 4).tolist()} rad: "
                            "move it there first", "kortex")
        out("safety limits: " + json.dumps(limits.describe()))
        out("dry run: nothing will be sent to the arm" if args.dry_run else "LIVE: the arm will move")
        if prompt("type 'enable' to start (Ctrl-C stops the arm): ").strip() != "enable":
            out("not enabled; nothing sent")
            return 0
        if args.realtime:
            out(request_realtime())
        with Operator() as op:
            ep = run_episode(robot, policy, ActionMap(meta, model), safety,
                             EncoderObservation(model, home, int(ctl["episode_steps"])), limits.nail.copy(), watchdog,
                             int(ctl["episode_steps"]), float(ctl["knock_force_N"]), dry_run=args.dry_run, operator=op,
                             observe=args.observe)
    finally:
        robot.stop()
        robot.close()
    timing = timing_summary(ep.periods, ep.lateness, dt, ep.deadline_misses)
    out(f"stopped: {ep.stop_reason}; jitter p99 {timing['jitter_ms_p99']:.3f} ms, deadline misses {timing['deadline_misses']}")
    doc = {"format": "hmamp-deploy-trace", "version": 1, "robot": "kortex", "dry_run": args.dry_run,
           "limits": limits.describe(), "timing": timing, "stop_reason": ep.stop_reason, "events": ep.events,
           "traces": [ep.trace]}
    for path in (args.trace, args.json):
        if path:
            write_json(path, doc)
    return 0
