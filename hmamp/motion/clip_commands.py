"""``hmamp motion inspect`` and ``hmamp motion synth``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hmamp.fileio import write_json
from hmamp.motion.clip import FUNCTION, ROLES, Clip, clip_paths, load_clip, peak_speed, save_clip

HUMAN_PEAK_SPEED = (1.5, 15.0)  # m/s, a hammer head swung by a person (3-7; the published clips: 2.9-3.4)


def clip_summary(clip: Clip, path: Path) -> dict[str, Any]:
    """Figures of one clip: timing, weight, per-role x/z ranges (m), head rise above the strike."""
    kp = clip.keypoints
    k = clip.strike_frame()
    return {
        "file": str(path),
        "name": clip.name,
        "frames": clip.num_frames,
        "duration_s": clip.duration,
        "fps": clip.fps,
        "weight": clip.weight,
        "strike_frame": k,
        "head_rise_m": float(kp[:, FUNCTION, 2].max() - kp[k, FUNCTION, 2]),
        "peak_head_speed_m_s": peak_speed(clip),
        "ranges_m": {
            role: {"x": [float(kp[:, i, 0].min()), float(kp[:, i, 0].max())],
                   "z": [float(kp[:, i, 2].min()), float(kp[:, i, 2].max())]}
            for i, role in enumerate(ROLES)
        },
    }


def _inspect(args: argparse.Namespace) -> int:
    summaries = []
    for path in clip_paths(args.paths):
        s = clip_summary(load_clip(path), path)
        summaries.append(s)
        print(f"{s['name']}  ({s['file']})")
        print(f"  frames {s['frames']}  duration {s['duration_s']:.3f} s  fps {s['fps']:.1f}  "
              f"weight {s['weight']:g}  strike frame {s['strike_frame']}  head rise {s['head_rise_m']:.3f} m")
        lo, hi = HUMAN_PEAK_SPEED
        v = s["peak_head_speed_m_s"]
        note = "" if lo <= v <= hi else (f"  <- a person swings a hammer at {lo:g}-{hi:g} m/s: was the frame rate "
                                         "right? (slow motion: give extract --fps the capture rate)")
        print(f"  peak head speed {v:.2f} m/s{note}")
        for role, r in s["ranges_m"].items():
            print(f"  {role:<9} x [{r['x'][0]:+.3f}, {r['x'][1]:+.3f}]  z [{r['z'][0]:+.3f}, {r['z'][1]:+.3f}]")
    if args.json:
        write_json(args.json, {"clips": summaries})
    return 0


def _synth(args: argparse.Namespace) -> int:
    from hmamp.motion.synthetic import synthetic_clip

    clip = synthetic_clip()
    save_clip(clip, args.out)
    print(f"wrote {clip.name}: {clip.num_frames} frames, {clip.duration:.3f} s -> {args.out}")
    return 0


def register(gsub: argparse._SubParsersAction) -> None:
    p = gsub.add_parser("inspect", help="validate clips and print their figures",
                        description="Validate reference clips (*_IMG2ARM.json) and summarise each one.")
    p.add_argument("paths", nargs="+", metavar="PATH", help="clip files or folders of *.json clips")
    p.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    p.set_defaults(func=_inspect)

    p = gsub.add_parser("synth", help="write the built-in synthetic hammering clip",
                        description="Generate the synthetic hammering clip (hmamp/data/synthetic_hammering.json).")
    p.add_argument("--out", required=True, metavar="PATH", help="where to write the clip (.json)")
    p.set_defaults(func=_synth)
