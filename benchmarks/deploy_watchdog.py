"""How fast the deploy loop stops when the sim robot process is killed or frozen mid-swing.

Run: ``python benchmarks/deploy_watchdog.py POLICY.onnx [--repeats 10] [--realtime]``.
Each repeat starts the sim robot, plays the shipped policy's strike, and 1.0 s in (mid-swing)
sends SIGKILL or SIGSTOP; it reports the time from the signal to the stop engaging, ms (runs
that stopped for another reason first, e.g. a loop that fell behind on a loaded machine, are
listed apart).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import threading
import time

import numpy as np


def one(policy, fault: str, realtime: bool) -> tuple[float, str]:
    from hmamp.deploy.actions import ActionMap
    from hmamp.deploy.limits import SafetyLimits
    from hmamp.deploy.loop import run_episode
    from hmamp.deploy.safety import SafetyLayer
    from hmamp.deploy.sim_client import SimRobot
    from hmamp.deploy.watchdog import Watchdog
    from hmamp.sim.observation import EncoderObservation
    from hmamp.tasks.hammer.scene import load_model

    meta, model = policy.meta, load_model()
    limits = SafetyLimits.from_sidecar(meta, (0.6, 0.0))
    robot = SimRobot(perturb=False, realtime=realtime)
    at = {}

    def fault_it() -> None:
        time.sleep(1.0)
        at["t"] = time.monotonic()
        os.kill(robot.process.pid, signal.SIGKILL if fault == "kill" else signal.SIGSTOP)

    try:
        robot.reset((0.6, 0.0), seed=0)
        time.sleep(0.05)
        threading.Thread(target=fault_it, daemon=True).start()
        ep = run_episode(robot, policy, ActionMap(meta, model), SafetyLayer(limits, model),
                         EncoderObservation(model, np.asarray(meta["home_qpos"]), 152), limits.nail.copy(),
                         Watchdog(float(meta["control"]["dt_s"])), 152)
    finally:
        if fault == "freeze":
            os.kill(robot.process.pid, signal.SIGCONT)
        robot.close()
    return (ep.stop_time - at["t"]) * 1e3, ep.stop_reason


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy")
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--realtime", action="store_true", help="SCHED_FIFO for the loop and the sim robot")
    args = ap.parse_args()
    from hmamp.deploy.loop import request_realtime
    from hmamp.deploy.runtime import OnnxPolicy

    sched = request_realtime() if args.realtime else "normal scheduling"
    policy = OnnxPolicy(args.policy)
    out = {"scheduling": sched}
    for fault in ("kill", "freeze"):
        runs = [one(policy, fault, args.realtime) for _ in range(args.repeats)]
        ms = np.array([t for t, why in runs if why.startswith("no fresh robot state")])
        other = [why for _, why in runs if not why.startswith("no fresh robot state")]
        if not len(ms):
            out[fault] = {"repeats": len(runs), "stopped_earlier_for": other}
            continue
        out[fault] = {"repeats": len(runs), "stopped_earlier_for": other, "stop_after_ms_min": round(float(ms.min()), 2),
                      "stop_after_ms_median": round(float(np.median(ms)), 2), "stop_after_ms_max": round(float(ms.max()), 2),
                      "limit_ms": 2 * 1e3 * float(policy.meta["control"]["dt_s"])}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
