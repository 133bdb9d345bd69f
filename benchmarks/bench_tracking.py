"""Tool tracking error on the project's rendered hammering videos: the tracker before and with
the rigid check, side by side, against the 2 px goal; and on the marked-tool footage (a swing at
human speed filmed at 240 and at 30 fps: blur, noise, a lighting change, a marker hidden), the
tool found by its printed markers beside the markerless tracker.

    python benchmarks/bench_tracking.py [--only points|marked] [--json PATH]

For each video: the four tool points (grasp, handle, mid, function) are marked on the first frame
at their true positions and tracked (hmamp.motion.tracking); the error is the distance to the
rendered ground truth, px, over the point-frames the tracker reports tracked. Also: how many
point-frames it reports lost, how many hidden ones it reported, how many tracked ones are off by
more than 5 px (must be 0), and ms per frame, for each tracker variant in TRACKERS.

Marked footage (MARKED_CASES, hmamp.motion.marked_video): per video and mode ("markerless": the
four tool points tracked as extract does without markers; "markers": the pose of the markers
detected in each frame carries them), over the frames where the mode reports the whole tool:
the tool-angle error (grasp -> mid axis, degrees) and the worst point's error (px), and the frames
where it reports the tool lost.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hmamp.fileio import write_json
from hmamp.errors import UserError
from hmamp.motion.clip import ROLES
from hmamp.motion.marked_video import Filming, render_marked_video
from hmamp.motion.markers import MarkerTool
from hmamp.motion.synthetic_video import HARD_VIDEO, Style, render_video
from hmamp.motion.tracking import TrackerParams, track_frames
from hmamp.motion.video import TOOL_ROLES, iter_frames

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


MARKED_CASES = {
    "marked, 240 fps, 1/480 s": Filming(fps=240, shutter_s=1 / 480),
    "marked, 30 fps, 1/60 s": Filming(fps=30, shutter_s=1 / 60),
}


def marked_tool(frames: list[np.ndarray], tool0: np.ndarray, mode: str) -> np.ndarray:
    """``(T, 4, 2)`` tool points px, NaN in the frames where ``mode`` reports the tool lost."""
    if mode == "markers":
        mt = MarkerTool(frames[0])
        fits = [mt.frames[0].fit] + [mt.update(f).fit for f in frames[1:]]
        return np.array([f.apply(tool0) if f is not None else np.full((4, 2), np.nan) for f in fits])
    r = track_frames(frames, tool0, TOOL_ROLES, groups=[[0, 1, 2, 3]])
    pts = r.points.copy()
    pts[r.lost.any(axis=1)] = np.nan  # the whole tool, as for the markers
    return pts


def run_marked(folder: Path) -> list[dict]:
    rows = []
    for k, (name, filming) in enumerate(MARKED_CASES.items()):
        v = render_marked_video(folder / f"marked{k}.mp4", filming)
        frames = list(iter_frames(v.path))
        for mode in ("markerless", "markers"):
            t0 = time.perf_counter()
            try:
                pts = marked_tool(frames, v.keypoints[0, 4:], mode)
            except UserError as e:
                rows.append({"case": name, "mode": mode, "error": e.line()})
                continue
            seconds = time.perf_counter() - t0
            seen = np.isfinite(pts).all(axis=(1, 2))
            err = np.linalg.norm(pts - v.keypoints[:, 4:], axis=-1).max(axis=1)[seen]
            d, d0 = pts[:, 2] - pts[:, 0], v.keypoints[:, 6] - v.keypoints[:, 4]
            turn = np.arctan2(d[:, 1], d[:, 0]) - np.arctan2(d0[:, 1], d0[:, 0])
            ang = np.degrees(np.abs(np.angle(np.exp(1j * turn))))[seen]
            rows.append({
                "case": name, "mode": mode, "frames": v.num_frames, "head_px_per_frame": v.max_head_speed(),
                "angle_error_mean_deg": float(ang.mean()), "angle_error_max_deg": float(ang.max()),
                "point_error_mean_px": float(err.mean()), "point_error_max_px": float(err.max()),
                "within_2px": float((err <= 2).sum() / v.num_frames), "lost_frames": int((~seen).sum()),
                "ms_per_frame": 1000 * seconds / v.num_frames,
            })
    return rows


def print_marked(rows: list[dict]) -> None:
    print("marked-tool footage: errors over the frames reported tracked (the worst tool point)")
    print(f"{'case':26s} {'mode':11s} {'angle deg':>15s} {'point px':>15s} {'<=2px':>6s} {'lost':>8s} {'ms/fr':>6s}")
    print(f"{'':26s} {'':11s} {'mean':>7s} {'max':>7s} {'mean':>7s} {'max':>7s}")
    for r in rows:
        if "error" in r:
            print(f"{r['case']:26s} {r['mode']:11s} {r['error']}")
            continue
        print(f"{r['case']:26s} {r['mode']:11s} {r['angle_error_mean_deg']:7.2f} {r['angle_error_max_deg']:7.2f} "
              f"{r['point_error_mean_px']:7.2f} {r['point_error_max_px']:7.2f} {100 * r['within_2px']:5.1f}% "
              f"{r['lost_frames']:>3d}/{r['frames']:<4d} {r['ms_per_frame']:6.1f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("points", "marked"), help="run one of the two tables (default: both)")
    ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    marked: list[dict] = []
    with tempfile.TemporaryDirectory() as d:
        if args.only != "points":
            marked = run_marked(Path(d))
            print_marked(marked)
        if args.only == "marked":
            if args.json:
                write_json(args.json, {"marked": marked})
            return 0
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
        write_json(args.json, {"goal_px": GOAL_PX, "pass": ok, "cases": rows, "marked": marked})
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
