"""Tool tracking error on the project's rendered hammering videos: the tracker before and with
the rigid check, side by side, against the 2 px goal.

    python benchmarks/bench_tracking.py [--json PATH]

For each video: the four tool points (grasp, handle, mid, function) are marked on the first frame
at their true positions and tracked (hmamp.motion.tracking); the error is the distance to the
rendered ground truth, px, over the point-frames the tracker reports tracked. Also: how many
point-frames it reports lost, how many hidden ones it reported, how many tracked ones are off by
more than 5 px (must be 0), and ms per frame, for each tracker variant in TRACKERS.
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
from hmamp.motion.synthetic_video import HARD_VIDEO, Style, render_video
from hmamp.motion.tracking import TrackerParams, track_frames
from hmamp.motion.video import iter_frames

GOAL_PX = 2.0
CASES = {
    "320x240 clean": dict(size=(320, 240)),
    "320x240 facing left": dict(size=(320, 240), facing="left"),
    "320x240 head hidden 30-32": dict(size=(320, 240), occlude=range(30, 33)),
    "640x480 clean": dict(size=(640, 480)),
    "hard (checkers, blur, 32px/fr)": HARD_VIDEO,
    "hard, 2x the blur": {**HARD_VIDEO, "style": Style(markers="checker", lines=True, extra_markers=True,
                                                       blur=6, exposure=0.6)},
}
# "old": LK alone, as before. The rest add the rigid check, then differ in how a point the check
# refuses is looked for again: LK from the fit's prediction ("+rigid,lk"); also a turned-template
# search ("+tmpl"); also every point anchored to its turned first-frame patch ("+anchor"); and
# "new" (the default), the anchor also trying the patch motion-blurred.
TRACKERS = {
    "old": TrackerParams(rigid_check=False),
    "+rigid,lk": TrackerParams(anchor=False, recover=("lk",)),
    "+tmpl": TrackerParams(anchor=False),
    "+anchor": TrackerParams(smears=()),
    "new": TrackerParams(),
}


def run_case(folder: Path, name: str, kwargs: dict) -> list[dict]:
    v = render_video(folder / f"case{list(CASES).index(name)}.mp4", **kwargs)
    frames = list(iter_frames(v.path))
    rows = []
    for tracker, params in TRACKERS.items():
        t0 = time.perf_counter()
        r = track_frames(frames, v.keypoints[0], ROLES, groups=[[4, 5, 6, 7]], params=params)
        seconds = time.perf_counter() - t0
        tool = slice(4, 8)
        tracked = ~r.lost[:, tool]
        err = np.linalg.norm(r.points[:, tool] - v.keypoints[:, tool], axis=-1)[tracked]
        hidden = v.occluded[:, tool]
        rows.append({
            "case": name, "tracker": tracker, "frames": v.num_frames, "max_speed_px_per_frame": v.max_speed(),
            "tool_error_mean_px": float(err.mean()), "tool_error_max_px": float(err.max()),
            "tracked_point_frames": int(tracked.sum()), "lost_point_frames": int((~tracked).sum()),
            "hidden_point_frames": int(hidden.sum()), "hidden_reported_lost": int((hidden & ~tracked).sum()),
            "tracked_over_5px": int((err > 5).sum()), "track_ms_per_frame": 1000 * seconds / v.num_frames,
        })
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        rows = [row for name, kw in CASES.items() for row in run_case(Path(d), name, kw)]
    print(f"tool tracking error over the point-frames reported tracked (goal <= {GOAL_PX:g} px)")
    print(f"{'case':32s} {'tracker':10s} {'mean px':>8s} {'max px':>8s} {'>5px':>5s} {'lost':>9s} "
          f"{'hidden->lost':>12s} {'ms/frame':>9s}")
    for r in rows:
        n = r["tracked_point_frames"] + r["lost_point_frames"]
        print(f"{r['case']:32s} {r['tracker']:10s} {r['tool_error_mean_px']:8.3f} {r['tool_error_max_px']:8.3f} "
              f"{r['tracked_over_5px']:5d} {r['lost_point_frames']:>4d}/{n:<4d} "
              f"{r['hidden_reported_lost']:>5d}/{r['hidden_point_frames']:<6d} {r['track_ms_per_frame']:9.2f}")
    new = [r for r in rows if r["tracker"] == "new"]
    ok = all(r["tool_error_max_px"] <= GOAL_PX for r in new)
    print("PASS" if ok else "FAIL", f"(new tracker: max {max(r['tool_error_max_px'] for r in new):.3f} px)")
    if args.json:
        write_json(args.json, {"goal_px": GOAL_PX, "pass": ok, "cases": rows})
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
