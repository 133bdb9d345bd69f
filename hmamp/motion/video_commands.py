"""``hmamp motion extract``: a video of a person hammering -> a reference clip;
``hmamp motion pick``: click the points for ``extract`` on the first frame."""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

from hmamp.errors import UserError
from hmamp.motion.retarget import CLIP_FPS


def register(gsub: argparse._SubParsersAction) -> None:
    p = gsub.add_parser(
        "extract", help="turn a side-view video of a person using a tool into a reference clip",
        description="Track the tool arm (pose) and four tool points through VIDEO, retarget them to the "
                    "Kinova Gen3 by direct mapping and write a clip in the authors' *_IMG2ARM.json format.")
    p.add_argument("video", metavar="VIDEO", help="video file (side view, the strike in the image plane)")
    p.add_argument("--tool-points", required=True, metavar="'x,y;x,y;x,y;x,y'",
                   help="tool points on the first frame, px: grasp; handle; mid (handle meets head); function (striking face)")
    p.add_argument("--tool-markers", metavar="DICT",
                   help="the tool carries printed markers of this dictionary (e.g. DICT_4X4_50, see 'hmamp motion "
                        "markers'): its pose is detected in every frame and carries the tool points "
                        "(default: track the tool points themselves)")
    p.add_argument("--marker-ids", type=int, nargs="+", metavar="ID",
                   help="with --tool-markers: the ids on the tool (default: every one seen on the first frame)")
    p.add_argument("--pose", choices=("points", "mediapipe"), default="points",
                   help="body keypoints: 'points' tracks --body-points; 'mediapipe' runs BlazePose (needs 'make pose'; default: points)")
    p.add_argument("--body-points", metavar="'x,y;x,y;x,y;x,y'",
                   help="with --pose points: hip; shoulder; elbow; wrist of the tool arm on the first frame, px")
    p.add_argument("--pose-model", metavar="PATH",
                   help="with --pose mediapipe: your own pose_landmarker_*.task file (default: $HMAMP_POSE_MODEL, "
                        "else the BlazePose full model that the pose environment's mediapipe ships)")
    p.add_argument("--arm", choices=("right", "left", "auto"), default="auto",
                   help="the person's tool arm for --pose mediapipe; auto = the better-seen arm (default)")
    p.add_argument("--out", metavar="PATH", help="clip file to write (default: <VIDEO stem>_IMG2ARM.json)")
    p.add_argument("--overlay", metavar="PATH", help="also write an MP4 with the keypoints drawn on the frames")
    p.add_argument("--name", help="clip Name (default: the video's file stem)")
    p.add_argument("--weight", type=float, default=1.0, help="clip MotionWeight (default: 1)")
    p.add_argument("--max-gap", type=int, default=5, metavar="FRAMES",
                   help="longest run of frames without the tool that is filled (rigid model); a longer one "
                        "during the swing stops with an error and writes nothing (default: 5)")
    p.add_argument("--fps", type=float,
                   help="the true capture rate: give it for slow motion (phones often write 30 in the file "
                        "for a 240 fps video); default: the capture rate in the file's metadata "
                        "(com.android.capture.fps), else the file's rate")
    p.add_argument("--clip-fps", type=float, default=CLIP_FPS,
                   help=f"rate of the clip written, resampled in real time (default: {CLIP_FPS:g})")
    p.add_argument("--no-crop", action="store_true",
                   help="keep every frame where the tool was seen (default: crop to the swing, wind-up start to strike)")
    p.add_argument("--json", metavar="PATH",
                   help="write the extraction report (each frame's tool status, the swing, crop, scale) as JSON")
    p.set_defaults(func=run_extract)

    m = gsub.add_parser(
        "markers", help="write a printable sheet of markers for the tool (PDF and PNG, true scale)",
        description="Write a sheet of ArUco / AprilTag markers at true scale: print it at 100 %, check the 5 cm "
                    "bar with a ruler, and tape the markers flat on the tool's handle and head, facing the camera. "
                    "Then 'hmamp motion extract VIDEO --tool-markers DICT' finds the tool in every frame.")
    m.add_argument("--out", required=True, metavar="PATH", help="the sheet: PATH.pdf and PATH.png are written")
    m.add_argument("--dict", default="DICT_4X4_50", metavar="DICT",
                   help="marker dictionary, e.g. DICT_4X4_50, DICT_APRILTAG_36h11 (default: DICT_4X4_50)")
    m.add_argument("--ids", type=int, nargs="+", default=[0, 1, 2, 3], metavar="ID", help="marker ids (default: 0 1 2 3)")
    m.add_argument("--size", type=float, default=0.03, metavar="METRES",
                   help="side of each marker's black square, m (default: 0.03)")
    m.set_defaults(func=run_markers)

    q = gsub.add_parser(
        "pick", help="click the tool (and body) points on the first frame; prints the extract command",
        description="Serve a page on 127.0.0.1 (a free port) showing VIDEO's first frame: click the points in "
                    "the order named, preview the tracking, press Done. The 'hmamp motion extract' command "
                    "is printed and saved, and the server exits (Ctrl-C also stops it).")
    q.add_argument("video", metavar="VIDEO", help="video file")
    q.add_argument("--pose", choices=("points", "mediapipe"), default="points",
                   help="'points': click hip, shoulder, elbow, wrist too; 'mediapipe': the tool points only (default: points)")
    q.add_argument("--tool-markers", metavar="DICT",
                   help="the tool carries markers of this dictionary: they are shown on the page, the preview "
                        "follows them, and the command printed uses them")
    q.add_argument("--save", metavar="PATH", help="file for the command (default: <VIDEO stem>_extract.sh)")
    q.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default: a free one)")
    q.add_argument("--open", action="store_true", help="also open the page in the default browser")
    q.set_defaults(func=run_pick)


def needs_opencv(module: str, what: str, where: str):
    """Import ``module`` (which imports OpenCV); without OpenCV a one-line user error naming ``what``."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        if e.name != "cv2":
            raise
        raise UserError(f"{what} needs OpenCV: pip install 'hmamp[video]'", where) from None


def run_markers(args: argparse.Namespace) -> int:
    write_sheet = needs_opencv("hmamp.motion.markers", "the marker sheet", "hmamp motion markers").write_sheet

    files = write_sheet(args.out, args.dict, args.ids, args.size)
    print(f"wrote {' and '.join(map(str, files))}: {args.dict} ids {' '.join(map(str, args.ids))}, "
          f"{1000 * args.size:g} mm; print at 100 % and check the 50 mm bar")
    return 0


def run_pick(args: argparse.Namespace) -> int:
    pick = needs_opencv("hmamp.motion.pick", "picking points", "hmamp motion pick")
    if not 0 <= args.port <= 65535:
        raise UserError(f"must be 0-65535, got {args.port}", "--port")
    save = Path(args.save) if args.save else Path(f"{Path(args.video).stem}_extract.sh")

    def ready(url: str) -> None:
        print(f"pick the points in your browser: {url}  (Ctrl-C to stop)", flush=True)
        if args.open:
            import webbrowser

            webbrowser.open(url)

    try:
        command = pick.serve(args.video, args.pose, save, args.port, ready, args.tool_markers)
    except OSError as e:
        raise UserError(f"cannot listen on 127.0.0.1:{args.port}: {e.strerror}", "--port") from None
    print(command)
    print(f"saved to {save}")
    return 0


def run_extract(args: argparse.Namespace) -> int:
    vid = needs_opencv("hmamp.motion.video", "video extraction", "hmamp motion extract")
    from hmamp.fileio import write_json
    from hmamp.motion.clip import save_clip

    if args.max_gap < 0:
        raise UserError(f"must be >= 0, got {args.max_gap}", "--max-gap")
    for opt, v in (("--fps", args.fps), ("--clip-fps", args.clip_fps)):
        if v is not None and not 1.0 <= v <= 2000.0:
            raise UserError(f"must be 1-2000 frames per second, got {v:g}", opt)
    if args.marker_ids and not args.tool_markers:
        raise UserError("needs --tool-markers DICT", "--marker-ids")
    if args.tool_markers:
        from hmamp.motion.markers import check_ids, dictionary

        dictionary(args.tool_markers)
        if args.marker_ids:
            check_ids(args.tool_markers, args.marker_ids, "--marker-ids")
    tool = vid.parse_points(args.tool_points, vid.TOOL_ROLES, "--tool-points")
    if args.pose == "points":
        if args.body_points is None:
            raise UserError("--pose points needs --body-points 'x,y;x,y;x,y;x,y' (hip; shoulder; elbow; wrist)",
                            "--body-points")
        body = vid.parse_points(args.body_points, vid.MARKED_BODY_ROLES, "--body-points")
        info = vid.open_video(args.video, args.fps)
        w, h = info.size
        for role, (x, y) in zip(vid.MARKED_BODY_ROLES, body):
            if not (0 <= x <= w - 1 and 0 <= y <= h - 1):
                raise UserError(f"body point {role!r} ({x:g}, {y:g}) is outside the {w}x{h} frame", "--body-points")
        detector = vid.PointsPoseDetector(body)
    else:
        detector = vid.MediaPipePoseDetector(args.pose_model)
    result = vid.extract(args.video, tool, detector, arm=args.arm, name=args.name, max_gap=args.max_gap,
                         fps=args.fps, crop=not args.no_crop, tool_markers=args.tool_markers,
                         marker_ids=args.marker_ids, clip_fps=args.clip_fps)
    result.clip.weight = args.weight
    out = Path(args.out) if args.out else Path(f"{Path(args.video).stem}_IMG2ARM.json")
    save_clip(result.clip, out)
    result.report["clip"] = str(out)
    if args.overlay:
        vid.write_overlay(args.video, args.overlay, result, result.report["fps"])
        result.report["overlay"] = args.overlay
    if args.json:
        write_json(args.json, result.report)
    r = result.report
    lost = "; ".join(f"{k} {v}" for k, v in r["lost_frames"].items()) or "none"
    print(f"wrote {out}: {r['clip_frames']} frames at {r['clip_fps']:g} fps ({r['clip_duration_s']:.3f} s) from "
          f"frames {r['crop'][0]}-{r['crop'][1] - 1} of {r['frames']} at {r['fps']:g} fps ({r['fps_source']}), scale "
          f"{1000 * r['mapping']['scale_m_per_px']:.3f} mm/px{', mirrored' if r['mapping']['mirrored'] else ''}; "
          f"peak head speed {r['peak_head_speed_m_s']:.2f} m/s; lost frames: {lost}")
    print(f"swing: {r['swing']['why']}")
    print("tool: " + "; ".join(f"{k} in frames {v}" for k, v in r["tool_frames"].items()))
    if r.get("markers_refused"):
        print("markers refused (disagreeing with the others): "
              + "; ".join(f"id {k} in frames {v}" for k, v in r["markers_refused"].items()))
    if r.get("rigid_predicted"):
        print("lost tool points placed by the rigid fit of the others: "
              + "; ".join(f"{k} {v}" for k, v in r["rigid_predicted"].items()))
    if r.get("rigid_rejected"):
        print("tool points refused by the rigid check (tracked onto something else): "
              + "; ".join(f"{k} {v}" for k, v in r["rigid_rejected"].items()))
    if r.get("rigid_failed_frames"):
        print(f"rigid fit of the tool failed in frames {', '.join(r['rigid_failed_frames'])}")
    return 0
