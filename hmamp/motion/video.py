"""Video -> body pose + tool tracking -> retargeted reference clip (SPEC section 1).

The body comes from a :class:`PoseDetector`: :class:`PointsPoseDetector` follows hip, shoulder,
elbow and wrist marked on the first frame (markers on the joints, no model needed);
:class:`hmamp.motion.pose.MediaPipePoseDetector` runs BlazePose on every frame (in the pose
environment). The four tool points (grasp, handle, mid, function) are marked on the first frame
and followed by the tracker of :mod:`hmamp.motion.tracking`, which checks them against each other
as one rigid body. :func:`extract` joins them, fills short gaps (a tool point lost while the rest
of the tool was verified is put where the rigid fit says, the rest interpolated) and hands the
image keypoints to :func:`hmamp.motion.retarget.retarget`.
"""

from __future__ import annotations

import re
import subprocess
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Protocol, Sequence

import cv2
import imageio_ffmpeg
import numpy as np

from hmamp.errors import UserError
from hmamp.fileio import atomic_path
from hmamp.motion.clip import ROLES, Clip, peak_speed
from hmamp.motion.pose import (BODY_ROLES, MEDIAPIPE_LANDMARKS, MediaPipePoseDetector, PoseFrame,  # noqa: F401
                               resolve_pose_model)
from hmamp.motion.retarget import CLIP_FPS, retarget
from hmamp.motion.swing import find_swing
from hmamp.motion.tool_track import (FRAME_STATUS, TOOL_ROLES, ToolTrack, tool_from_markers,  # noqa: F401
                                     tool_from_points, track_tool_markers)
from hmamp.motion.tracking import PointTracker, TrackerParams, fill_gaps, frames_text, lost_runs
from hmamp.progress import bar

MARKED_BODY_ROLES = BODY_ROLES[:4]  # what --body-points marks


def parse_points(text: str, names: Sequence[str], option: str) -> np.ndarray:
    """``"x,y;x,y;..."`` -> ``(len(names), 2)`` px; a malformed string is a UserError."""
    parts = [p.strip() for p in str(text).strip().strip(";").split(";")]
    if len(parts) != len(names):
        raise UserError(f"expected {len(names)} points 'x,y' separated by ';' ({', '.join(names)}), "
                        f"got {len(parts)}", option)
    out = np.empty((len(names), 2))
    for i, (part, name) in enumerate(zip(parts, names)):
        m = re.fullmatch(r"\s*([-+]?\d+(?:\.\d*)?|[-+]?\.\d+)\s*,\s*([-+]?\d+(?:\.\d*)?|[-+]?\.\d+)\s*", part)
        if m is None:
            raise UserError(f"point {i + 1} ({name}) must be 'x,y' in pixels, got {part!r}", option)
        out[i] = float(m.group(1)), float(m.group(2))
    return out


@dataclass
class VideoInfo:
    path: Path
    fps: float  # the true capture rate
    size: tuple[int, int]  # (width, height) px
    frame_count: int  # as the container says (may be approximate)
    fps_source: str = "container"  # where fps came from: "--fps", a metadata tag's name, "container"


CAPTURE_RATE_TAGS = ("com.android.capture.fps",)  # metadata of slow-motion files: the rate filmed at


def capture_fps(path: str | Path) -> tuple[float, str] | None:
    """The capture rate a slow-motion file states in its metadata (and the tag's name), if any.

    Phones write slow motion with a 30 fps playback rate in the container; Android keeps the rate
    it filmed at in ``com.android.capture.fps``. Read with the ffmpeg that imageio-ffmpeg ships.
    """
    try:
        res = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", f"file:{path}"],
                             capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    for tag in CAPTURE_RATE_TAGS:
        m = re.search(rf"^\s*{re.escape(tag)}\s*:\s*([0-9.]+)\s*$", res.stderr, re.M)
        if m and 1.0 <= float(m.group(1)) <= 2000.0:
            return float(m.group(1)), tag
    return None


def open_video(path: str | Path, fps: float | None = None) -> VideoInfo:
    """Check that ``path`` is a readable video with at least one frame; its true frame rate is
    ``fps`` if given, else the capture rate in its metadata (slow motion), else the container's."""
    p = Path(path)
    if not p.is_file():
        raise UserError("video file not found", str(p))
    cap = cv2.VideoCapture(str(p))
    try:
        if not cap.isOpened():
            raise UserError("cannot read the video (unknown format or damaged file)", str(p))
        ok, frame = cap.read()
        if not ok or frame is None:
            raise UserError("the video has no frames", str(p))
        rate, source = float(cap.get(cv2.CAP_PROP_FPS) or 0.0), "container"
        if fps:
            rate, source = fps, "--fps"
        elif (stated := capture_fps(p)) is not None:
            rate, source = stated
        if not (np.isfinite(rate) and 1.0 <= rate <= 2000.0):
            raise UserError(f"the video does not say its frame rate ({rate:g}); give --fps", str(p))
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        return VideoInfo(p, rate, (frame.shape[1], frame.shape[0]), max(count, 1), source)
    finally:
        cap.release()


def iter_frames(path: str | Path) -> Iterator[np.ndarray]:
    """The video's frames, BGR uint8, one at a time."""
    cap = cv2.VideoCapture(str(path))
    try:
        while True:
            ok, frame = cap.read()
            if not ok:
                return
            yield frame
    finally:
        cap.release()


class PoseDetector(Protocol):
    """Finds the tool arm in each frame of a video, frames given in order."""

    sides: tuple[str, ...]

    def detect(self, frame: np.ndarray, timestamp_ms: int) -> PoseFrame | None:
        """Body keypoints in ``frame`` (BGR), or None if no person is found."""
        ...

    def close(self) -> None: ...


class PointsPoseDetector:
    """Hip, shoulder, elbow and wrist marked on the first frame and tracked (Lucas–Kanade).

    For videos with markers on the joints; needs no model. The hand is not marked (visibility 0).
    """

    sides = ("marked",)

    def __init__(self, body_points: np.ndarray, params: TrackerParams | None = None, where: str = "--body-points") -> None:
        self.points = np.asarray(body_points, dtype=np.float64).reshape(len(MARKED_BODY_ROLES), 2)
        self.params = params
        self.where = where
        self.tracker: PointTracker | None = None

    def detect(self, frame: np.ndarray, timestamp_ms: int) -> PoseFrame | None:
        if self.tracker is None:
            self.tracker = PointTracker(frame, self.points, MARKED_BODY_ROLES, params=self.params, where=self.where)
            pts = self.points
        else:
            pts, _ = self.tracker.update(frame)
        xy = np.full((1, len(BODY_ROLES), 2), np.nan)
        xy[0, :4] = pts
        vis = np.zeros((1, len(BODY_ROLES)))
        vis[0, :4] = np.isfinite(pts).all(axis=1)
        return PoseFrame(self.sides, xy, vis)

    def close(self) -> None:
        self.tracker = None


def choose_side(poses: Sequence[PoseFrame | None], arm: str) -> int:
    """Index into ``sides`` of the tool arm: as asked, or (``auto``) the best-seen arm
    (mean visibility of shoulder, elbow, wrist and hand over the frames)."""
    found = [p for p in poses if p is not None]
    sides = found[0].sides
    if len(sides) == 1:
        return 0
    if arm in sides:
        return sides.index(arm)
    vis = np.mean([p.visibility[:, 1:] for p in found], axis=(0, 2))
    return int(np.argmax(vis))


@dataclass
class Extraction:
    """What :func:`extract` found: the clip, the image tracks and a JSON-able report."""

    clip: Clip
    keypoints_px: np.ndarray  # (T, 8, 2) tracked px before filling, NaN where lost, ROLES order, all frames
    filled_px: np.ndarray  # (T', 8, 2) after gap filling, frames [kept[0], kept[1])
    kept: tuple[int, int]
    report: dict = field(default_factory=dict)


def _track_video(info, tool: np.ndarray, detector: PoseDetector, tool_markers: str | None,
                 marker_ids: Sequence[int] | None, params: TrackerParams | None, max_gap: int,
                 progress: bool) -> tuple[list[PoseFrame | None], ToolTrack]:
    """The person's pose in every frame and the tool's track (pixels) over the whole video."""
    frames = iter_frames(info.path)
    first = next(frames)
    poses: list[PoseFrame | None] = []
    try:
        with bar(info.frame_count, "tracking", unit="frame", disable=not progress) as pbar:
            def on_frame(t: int, frame: np.ndarray) -> None:
                poses.append(detector.detect(frame, int(round(1000.0 * t / info.fps))))
                pbar.update(1)

            if tool_markers:
                marks = track_tool_markers(first, frames, tool_markers, marker_ids, on_frame)
            else:
                tracker = PointTracker(first, tool, TOOL_ROLES, groups=[list(range(4))], params=params,
                                       where="--tool-points")
                tool_track = [tool.copy()]
                on_frame(0, first)
                for t, frame in enumerate(frames, start=1):
                    tool_track.append(tracker.update(frame)[0])
                    on_frame(t, frame)
    finally:
        frames.close()
        detector.close()
    if not any(p is not None for p in poses):
        raise UserError("no person found in any frame", str(info.path))
    return poses, (tool_from_markers(marks, tool, max_gap) if tool_markers
                   else tool_from_points(tracker, tool_track, max_gap))


def _arm_points(poses: Sequence[PoseFrame | None], side: int, min_visibility: float) -> np.ndarray:
    """``(frames, 4, 2)`` pixels of the chosen side's hip, shoulder, elbow and wrist; NaN where unseen."""
    body = np.full((len(poses), 4, 2), np.nan)
    for t, p in enumerate(poses):
        if p is not None:
            seen = p.visibility[side, :4] >= min_visibility
            body[t, seen] = p.image_xy[side, :4][seen]
    return body


def extract(video: str | Path, tool_points: np.ndarray, detector: PoseDetector, *, arm: str = "auto",
            name: str | None = None, max_gap: int = 5, min_visibility: float = 0.5, fps: float | None = None,
            crop: bool = True, params: TrackerParams | None = None, tool_markers: str | None = None,
            marker_ids: Sequence[int] | None = None, clip_fps: float | None = CLIP_FPS,
            progress: bool = True) -> Extraction:
    """Run pose detection and tool tracking over ``video`` and retarget the result to a clip.

    ``tool_markers``: the ArUco / AprilTag dictionary of the markers on the tool (their pose in
    each frame carries the tool points); None tracks the tool points themselves. ``fps``: the
    true capture rate (slow motion), overriding the container's. Raises a UserError, writing
    nothing, when the tool was lost for more than ``max_gap`` frames during the swing.
    """
    info = open_video(video, fps)
    where = str(info.path)
    tool = np.asarray(tool_points, dtype=np.float64).reshape(len(TOOL_ROLES), 2)
    w, h = info.size
    for role, (x, y) in zip(TOOL_ROLES, tool):
        if not (0 <= x <= w - 1 and 0 <= y <= h - 1):
            raise UserError(f"tool point {role!r} ({x:g}, {y:g}) is outside the {w}x{h} frame", "--tool-points")
    poses, tt = _track_video(info, tool, detector, tool_markers, marker_ids, params, max_gap, progress)
    side = choose_side(poses, arm)
    side_name = next(p for p in poses if p is not None).sides[side]
    body = _arm_points(poses, side, min_visibility)
    n = len(poses)
    tool_px, tool_filled, lost_tool, report_tool = tt.points, tt.filled, ~tt.seen, tt.report
    still_lost = ~np.isfinite(tool_filled).all(axis=(1, 2))
    status = np.where(~lost_tool, 0, np.where(still_lost, 2, 1))
    tool_length = float(np.linalg.norm(tool[3] - tool[0]))
    swing = find_swing(tool_filled[:, 3], still_lost, info.fps, tool_length, max_gap, where=where)
    c0, c1 = swing.crop(info.fps) if crop else swing.seen
    kp = np.concatenate([body, tool_px], axis=1)
    span = np.concatenate([body, tool_filled], axis=1)[c0:c1]  # the tool is whole here; the body may have gaps
    filled, gaps = fill_gaps(span, ROLES, max_gap, where=where)
    if c0 + gaps.start > swing.start or c0 + gaps.stop <= swing.strike:  # the body's loss cut into the swing
        cut = "; ".join(f"{k!r} lost in frames {frames_text([(a + c0, b + c0) for a, b in v])}"
                        for k, v in gaps.cut.items())
        raise UserError(f"the body was lost during the swing (frames {swing.start}-{swing.strike}): {cut}; "
                        "is the arm visible at the marked points?", where)
    span0, (c0, c1) = c0, (c0 + gaps.start, c0 + gaps.stop)
    clip, summary = retarget(filled, info.fps, name or info.path.stem, info.size, crop=False,
                             clip_fps=clip_fps, where=where)
    summary["crop"] = [c0, c1]
    lost = ~np.isfinite(kp).all(axis=-1)
    report = {
        "video": where, "frames": n, "fps": info.fps, "fps_source": info.fps_source,
        "image_size": list(info.size),
        "pose": type(detector).__name__, "side": side_name, "tool": "markers" if tool_markers else "points",
        "lost_frames": {r: frames_text(lost_runs(lost[:, i])) for i, r in enumerate(ROLES) if lost[:, i].any()},
        "interpolated": {k: frames_text([(a + span0, b + span0) for a, b in v])
                         for k, v in gaps.interpolated.items()},
        **report_tool,
        "tool_frames": {s: frames_text(lost_runs(status == k)) for k, s in enumerate(FRAME_STATUS)
                        if (status == k).any()},
        "frame_status": [FRAME_STATUS[k] for k in status],
        "swing": {"start": swing.start, "strike": swing.strike, "why": swing.why},
        "kept_after_gaps": [c0, c1],
        "clip_frames": clip.num_frames, "clip_duration_s": clip.duration,
        "peak_head_speed_m_s": peak_speed(clip), **summary,
    }
    return Extraction(clip, kp, filled, (c0, c1), report)


SKELETON = ((0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (6, 7))
COLOURS = {"body": (60, 200, 60), "tool": (40, 160, 255), "lost": (0, 0, 255)}


def draw_overlay(frame: np.ndarray, kp: np.ndarray, lost: np.ndarray, label: str = "") -> np.ndarray:
    """``frame`` with the skeleton (hip-shoulder-elbow-wrist) and tool points ``kp (8, 2)`` drawn;
    points ``lost`` in this frame (interpolated) are red."""
    img = frame.copy()
    for a, b in SKELETON:
        if np.isfinite(kp[[a, b]]).all():
            colour = COLOURS["body"] if b <= 3 else COLOURS["tool"]
            cv2.line(img, tuple(np.round(kp[a]).astype(int)), tuple(np.round(kp[b]).astype(int)), colour, 2, cv2.LINE_AA)
    for i, p in enumerate(kp):
        if np.isfinite(p).all():
            colour = COLOURS["lost"] if lost[i] else (COLOURS["body"] if i < 4 else COLOURS["tool"])
            cv2.circle(img, tuple(np.round(p).astype(int)), 4, colour, -1, cv2.LINE_AA)
    if label:
        cv2.putText(img, label, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 2, cv2.LINE_AA)
        cv2.putText(img, label, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return img


@contextmanager
def video_writer(path: str | Path, size: tuple[int, int], fps: float,
                 metadata: dict[str, str] | None = None) -> Iterator[Callable[[np.ndarray], None]]:
    """Yield ``send(frame_bgr)``; frames stream into an H.264 MP4 (near-lossless), written atomically.
    ``metadata``: tags written into the file (any name: ffmpeg's ``use_metadata_tags``)."""
    w, h = size
    tags = [a for k, v in (metadata or {}).items() for a in ("-metadata", f"{k}={v}")]
    tags += ["-movflags", "use_metadata_tags"] if tags else []
    with atomic_path(path) as tmp:
        out = tmp.with_name(tmp.stem + ".mp4")  # ffmpeg picks the container from the extension
        try:
            writer = imageio_ffmpeg.write_frames(str(out), (w, h), fps=fps, codec="libx264", quality=None,
                                                 output_params=["-crf", "12", "-preset", "fast", *tags],
                                                 macro_block_size=1, ffmpeg_log_level="error")
            writer.send(None)
            try:
                yield lambda frame: writer.send(np.ascontiguousarray(frame[:, :, ::-1]))
            finally:
                writer.close()
            out.replace(tmp)
        finally:
            out.unlink(missing_ok=True)


def write_overlay(video: str | Path, out: str | Path, result: Extraction, fps: float, progress: bool = True) -> None:
    """An MP4 of the video with the extracted keypoints drawn on every frame (atomic write)."""
    a, b = result.kept
    c0, c1 = result.report["crop"]
    lost = ~np.isfinite(result.keypoints_px).all(axis=-1)
    size = tuple(result.report["image_size"])
    with bar(result.report["frames"], "overlay", unit="frame", disable=not progress) as pbar, \
            video_writer(out, size, fps) as send:
        for t, frame in enumerate(iter_frames(video)):
            kp = result.filled_px[t - a] if a <= t < b else result.keypoints_px[t]
            state = "clip" if c0 <= t < c1 else "cut"
            send(draw_overlay(frame, kp, lost[t], f"frame {t} ({state})"))
            pbar.update(1)
