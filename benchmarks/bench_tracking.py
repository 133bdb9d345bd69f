"""Tool tracking error on the project's rendered hammering videos, against the 2 px goal.

    python benchmarks/bench_tracking.py [--json PATH]

For each video: the four tool points (grasp, handle, mid, function) are marked on the first frame
at their true positions and tracked (hmamp.motion.tracking); the error is the distance to the
rendered ground truth, px, over clean frames (frames where the point is neither hidden nor
reported lost). Also prints how many hidden point-frames were reported lost.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hmamp.fileio import write_json
from hmamp.motion.clip import ROLES
from hmamp.motion.synthetic_video import render_video
from hmamp.motion.tracking import track_frames
from hmamp.motion.video import iter_frames

GOAL_PX = 2.0
CASES = {
    "320x240 clean": dict(size=(320, 240)),
    "320x240 facing left": dict(size=(320, 240), facing="left"),
    "320x240 head hidden 30-32": dict(size=(320, 240), occlude=range(30, 33)),
    "640x480 clean": dict(size=(640, 480)),
}


def run_case(folder: Path, name: str, kwargs: dict) -> dict:
    v = render_video(folder / f"case{list(CASES).index(name)}.mp4", **kwargs)
    frames = list(iter_frames(v.path))
    t0 = time.perf_counter()
    r = track_frames(frames, v.keypoints[0], ROLES, groups=[[4, 5, 6, 7]])
    seconds = time.perf_counter() - t0
    tool = slice(4, 8)
    clean = ~v.occluded[:, tool] & ~r.lost[:, tool]
    err = np.linalg.norm(r.points[:, tool] - v.keypoints[:, tool], axis=-1)[clean]
    hidden = v.occluded[:, tool]
    return {
        "case": name, "frames": v.num_frames, "tool_error_mean_px": float(err.mean()),
        "tool_error_max_px": float(err.max()), "clean_point_frames": int(clean.sum()),
        "hidden_point_frames": int(hidden.sum()), "hidden_reported_lost": int((hidden & r.lost[:, tool]).sum()),
        "false_lost": int((~hidden & r.lost[:, tool]).sum()), "track_ms_per_frame": 1000 * seconds / v.num_frames,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        rows = [run_case(Path(d), name, kw) for name, kw in CASES.items()]
    print(f"tool tracking error over clean frames (goal <= {GOAL_PX:g} px)")
    print(f"{'case':28s} {'mean px':>8s} {'max px':>8s} {'hidden->lost':>13s} {'false lost':>10s} {'ms/frame':>9s}")
    for r in rows:
        print(f"{r['case']:28s} {r['tool_error_mean_px']:8.3f} {r['tool_error_max_px']:8.3f} "
              f"{r['hidden_reported_lost']:>6d}/{r['hidden_point_frames']:<6d} {r['false_lost']:>10d} "
              f"{r['track_ms_per_frame']:9.2f}")
    ok = all(r["tool_error_max_px"] <= GOAL_PX for r in rows)
    print("PASS" if ok else "FAIL", f"(max {max(r['tool_error_max_px'] for r in rows):.3f} px)")
    if args.json:
        write_json(args.json, {"goal_px": GOAL_PX, "pass": ok, "cases": rows})
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
