"""The done-criteria run of issue 21: N strikes of an exported policy on the perturbed sim robot.

Run: ``python benchmarks/deploy_sim.py POLICY.onnx [--trials 50] [--seed 0] [--realtime] [--json OUT]
[--starve K MS]`` (``--starve``: every K-th period the loop loses MS ms, :mod:`hmamp.deploy.starve`)
(the same as ``hmamp deploy --robot sim --trials N --json OUT POLICY.onnx``, plus the load the
machine was under). Reports knock and backswing rates, limit violations measured in the robot
process, the loop's period jitter p50/p99/max and deadline misses.
"""

from __future__ import annotations

import argparse
import json
import os
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy")
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--realtime", action="store_true")
    ap.add_argument("--observe", choices=("reference", "measured"), default="reference")
    ap.add_argument("--json")
    ap.add_argument("--starve", nargs=2, type=float, metavar=("K", "MS"), help="every K-th period loses MS ms")
    args = ap.parse_args()
    from hmamp.deploy.runtime import OnnxPolicy
    from hmamp.deploy.starve import StarvedPolicy
    from hmamp.deploy.trials import run_sim_trials
    from hmamp.fileio import write_json

    load0 = os.getloadavg()
    t0 = time.monotonic()
    policy = OnnxPolicy(args.policy)
    played = StarvedPolicy(policy, int(args.starve[0]), args.starve[1] / 1e3) if args.starve else policy
    doc = run_sim_trials(played, policy.meta, args.trials, args.seed, realtime=args.realtime, observe=args.observe)
    doc.pop("traces")
    doc["starve"] = args.starve
    doc["machine"] = {"cpus": os.cpu_count(), "loadavg_before": load0, "loadavg_after": os.getloadavg(),
                      "wall_s": round(time.monotonic() - t0, 1)}
    print(json.dumps({"summary": doc["summary"], "scheduling": doc["scheduling"], "observe": doc["observe"], "machine": doc["machine"]}, indent=1))
    if args.json:
        write_json(args.json, doc)


if __name__ == "__main__":
    main()
