"""``hmamp export`` and ``hmamp deploy``."""

from __future__ import annotations

import argparse

from hmamp.cli_args import check_output_file, finite_float, positive_int
from hmamp.deploy.limits import VELOCITY_FRACTION
from hmamp.errors import UserError


def _fraction(text: str) -> float:
    v = finite_float("--speed-fraction")(text)
    if not 0.0 < v <= 1.0:
        raise UserError(f"must be in (0, 1], got {text}", "--speed-fraction")
    return v


def cmd_export(args: argparse.Namespace) -> int:
    from hmamp.deploy.export import export
    from hmamp.deploy.sidecar import sidecar_path

    check_output_file(args.out, "--out")
    meta = export(args.run, args.out)
    par = meta["parity"]
    print(f"wrote {args.out} and {sidecar_path(args.out)}: action mode {meta['action']['mode']}, "
          f"{meta['observation']['dim']} observations, parity max |diff| {par['max_abs_diff']:.3g} "
          f"on {par['observations']} observations ({par['random']} random, {par['recorded']} recorded)")
    return 0


def cmd_deploy(args: argparse.Namespace) -> int:
    if args.robot == "kortex":
        from hmamp.deploy.kortex import import_kortex

        import_kortex()  # first: without Kinova's wheel nothing else is worth doing
        if args.nail is None:
            raise UserError("give the nail's position in the robot base frame, m", "--nail X Y")
        if args.trials != 1:
            raise UserError("a real arm plays one strike per run", "--trials")
    elif args.ip:
        raise UserError("--ip is for --robot kortex", "--ip")
    check_output_file(args.json, "--json")
    check_output_file(args.trace, "--trace")
    from hmamp.deploy.runtime import OnnxPolicy

    policy = OnnxPolicy(args.policy)
    from hmamp.deploy.sidecar import scene_sha256

    if policy.meta["scene"].get("sha256") != scene_sha256():
        raise UserError("the policy was exported with another scene model; its forward kinematics would not match: "
                        "export it again with this version", args.policy)
    if args.robot == "sim":
        return _deploy_sim(args, policy)
    from hmamp.deploy.real import deploy_kortex

    return deploy_kortex(args, policy)


def _deploy_sim(args, policy) -> int:
    from hmamp.deploy.trials import run_sim_trials
    from hmamp.fileio import write_json

    doc = run_sim_trials(policy, policy.meta, args.trials, args.seed, dry_run=args.dry_run, perturb=not args.no_perturb,
                         velocity_fraction=args.speed_fraction, nail=args.nail, realtime=args.realtime,
                         observe=args.observe)
    s = doc["summary"]
    print(f"sim{' (dry run)' if args.dry_run else ''}, {doc['scheduling']}: {doc['trials']} trials, knock {100 * s['knock_rate']:.0f} %, "
          f"backswing {100 * s['backswing_rate']:.0f} %, limit violations {s['limit_violations']} "
          f"(after first contact: {s['impact_limit_violations']}), collisions {s['collisions']}; jitter p50 "
          f"{s['jitter_ms_p50']:.3f} / p99 {s['jitter_ms_p99']:.3f} / max {s['jitter_ms_max']:.3f} ms, "
          f"deadline misses {s['deadline_misses']}")
    traces = doc.pop("traces")
    if args.trace:
        write_json(args.trace, {"format": "hmamp-deploy-trace", "version": 1, "traces": traces})
    if args.json:
        from hmamp.deploy.report_doc import eval_document

        write_json(args.json, {**eval_document(doc, traces, policy.meta, args.policy), "deploy": doc})
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a run's policy as ONNX plus a JSON sidecar for a robot controller")
    p.add_argument("run", metavar="RUN_DIR", help="training run folder (its policy.pt or newest checkpoint)")
    p.add_argument("--out", required=True, metavar="POLICY.onnx", help="ONNX file to write (the sidecar goes beside it as .json)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("deploy", help="run an exported policy at 50 Hz through the safety layer on a robot",
                       description="Run POLICY.onnx in a 50 Hz loop: observation -> policy -> safety layer -> robot. "
                       "--robot sim starts the perturbed MuJoCo robot in its own process; --robot kortex drives a "
                       "Kinova Gen3 (untested on a real arm).")
    p.add_argument("policy", metavar="POLICY.onnx")
    p.add_argument("--robot", required=True, choices=("sim", "kortex"))
    p.add_argument("--ip", help="the Gen3's address (kortex; default 192.168.1.10)")
    p.add_argument("--username", default="admin", help="Kortex user (kortex)")
    p.add_argument("--password", default="admin", help="Kortex password (kortex)")
    p.add_argument("--nail", nargs=2, type=finite_float("--nail"), metavar=("X", "Y"),
                   help="nail position in the robot base frame, m (kortex: required; sim: every trial)")
    p.add_argument("--dry-run", action="store_true", help="run everything but send nothing to the arm")
    p.add_argument("--trials", type=positive_int("--trials"), default=1, help="sim: episodes on fresh nail placements")
    p.add_argument("--seed", type=int, default=0, help="sim: seed of the placements and perturbations")
    p.add_argument("--no-perturb", action="store_true", help="sim: nominal physics (1 period latency, no noise)")
    p.add_argument("--speed-fraction", type=_fraction, default=VELOCITY_FRACTION,
                   help=f"joint speed cap as a fraction of Kinova's limits (default {VELOCITY_FRACTION})")
    p.add_argument("--observe", choices=("reference", "measured"), default="reference",
                   help="joint state the policy sees: the commanded reference (default; free of the arm's "
                        "latency) or the measured joints")
    p.add_argument("--realtime", action="store_true", help="run the loop (and the sim robot) under SCHED_FIFO")
    p.add_argument("--json", metavar="OUT", help="write the trials' summary (hmamp report --eval reads it)")
    p.add_argument("--trace", metavar="OUT", help="write every period's state, commands and safety events as JSON")
    p.set_defaults(func=cmd_deploy)
