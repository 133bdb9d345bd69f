"""The four tool points through a video, as :func:`hmamp.motion.video.extract` gets them: from the
markers on the tool (their pose detected in each frame, :mod:`hmamp.motion.markers`) or from the
points themselves (:class:`hmamp.motion.tracking.PointTracker`); gaps of at most ``--max-gap``
frames filled, longer ones left lost (NaN) for :func:`hmamp.motion.swing.find_swing` to judge.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import numpy as np

from hmamp.motion.clip import ROLES
from hmamp.motion.gaps import frames_text, lost_runs
from hmamp.motion.markers import MarkerTool, interpolate_fit
from hmamp.motion.tracking import PointTracker

TOOL_ROLES = ROLES[4:]  # grasp, handle, mid, function

FRAME_STATUS = ("detected", "filled", "lost")  # the tool in a frame: seen, put back within --max-gap, neither


def fill_marker_gaps(fits: list, max_gap: int, centre: complex) -> list:
    """Fill runs of at most ``max_gap`` frames with no marker pose (None) inside the video: the
    rigid model interpolated between the poses either side (:func:`markers.interpolate_fit`)."""
    out = list(fits)
    for a, b in lost_runs(np.array([f is None for f in fits])):
        if a > 0 and b < len(fits) - 1 and b - a + 1 <= max_gap:
            f0, f1 = fits[a - 1], fits[b + 1]
            for t in range(a, b + 1):
                out[t] = interpolate_fit(f0, f1, (t - a + 1) / (b - a + 2), centre)
    return out


def track_tool_markers(first: np.ndarray, frames: Iterator[np.ndarray], dict_name: str, ids: Sequence[int] | None,
                       on_frame: Callable[[int, np.ndarray], None]) -> dict:
    """The tool's pose in every frame from the markers detected in it (:class:`markers.MarkerTool`);
    ``on_frame(t, frame)`` is called on each frame after its markers."""
    mt = MarkerTool(first, dict_name, ids)
    on_frame(0, first)
    for t, frame in enumerate(frames, start=1):
        mt.update(frame)
        on_frame(t, frame)
    return {"fits": [f.fit for f in mt.frames], "refused": [f.refused for f in mt.frames],
            "used": [f.used for f in mt.frames], "marker_ids": sorted(mt.ref), "dict_name": dict_name}


@dataclass
class ToolTrack:
    """The four tool points through the video."""

    points: np.ndarray  # (T, 4, 2) px as found, NaN where lost
    filled: np.ndarray  # (T, 4, 2) px, gaps of at most --max-gap frames filled (NaN: still lost)
    seen: np.ndarray  # (T,) bool: the whole tool was found in the frame
    report: dict


def tool_from_markers(marks: dict, tool: np.ndarray, max_gap: int) -> ToolTrack:
    """Tool points carried by the markers' pose (:func:`track_tool_markers`); short gaps filled
    by the rigid model between the poses either side."""
    fits = marks["fits"]
    centre = complex(*tool.mean(axis=0))

    def apply(fs: list) -> np.ndarray:
        return np.array([f.apply(tool) if f is not None else np.full((4, 2), np.nan) for f in fs])

    ids = marks["marker_ids"]
    refused = {str(i): frames_text(lost_runs(np.array([i in r for r in marks["refused"]])))
               for i in ids if any(i in r for r in marks["refused"])}
    return ToolTrack(apply(fits), apply(fill_marker_gaps(fits, max_gap, centre)),
                     np.array([f is not None for f in fits]),
                     {"tool_markers": marks["dict_name"], "marker_ids": ids, "markers_refused": refused})


def tool_from_points(tracker: PointTracker, track: list[np.ndarray], max_gap: int) -> ToolTrack:
    """Tool points tracked by :class:`PointTracker`; a point lost while others were verified goes
    where the rigid fit puts it (better than a straight line across a fast stroke), the other
    short gaps are interpolated."""
    points = np.array(track)
    lost = ~np.isfinite(points).all(axis=-1)
    # With 3+ verified the fit is checked; with only 2 it is not, so those fill no longer a gap
    # than interpolation would (--max-gap).
    pred = np.array(tracker.predicted)
    n_ok = (~lost).sum(axis=1)
    use = lost & (n_ok >= 2)[:, None] & np.isfinite(pred).all(axis=-1)
    for i in range(len(TOOL_ROLES)):
        for a, b in lost_runs(lost[:, i]):
            if b - a + 1 > max_gap:
                use[a:b + 1, i] &= n_ok[a:b + 1] >= 3
    filled = points.copy()
    filled[use] = pred[use]
    rej = np.array(tracker.rejected)

    def runs(mask: np.ndarray) -> dict[str, str]:
        return {r: frames_text(lost_runs(mask[:, i])) for i, r in enumerate(TOOL_ROLES) if mask[:, i].any()}

    report = {"rigid_predicted": runs(use), "rigid_rejected": runs(rej),
              "rigid_failed_frames": {str(t): w for t, w in enumerate(tracker.rigid_failed) if w}}
    return ToolTrack(points, interpolate_short_gaps(filled, max_gap), ~lost.any(axis=1), report)


def interpolate_short_gaps(points: np.ndarray, max_gap: int) -> np.ndarray:
    """``points (T, N, 2)`` with runs of NaN of at most ``max_gap`` frames inside the video
    interpolated linearly, per point; longer runs and runs at the ends stay NaN."""
    out = points.copy()
    t = np.arange(len(points))
    for i in range(points.shape[1]):
        lost = ~np.isfinite(points[:, i]).all(axis=-1)
        good = ~lost
        for a, b in lost_runs(lost):
            if a > 0 and b < len(points) - 1 and b - a + 1 <= max_gap:
                for d in range(points.shape[2]):
                    out[a:b + 1, i, d] = np.interp(t[a:b + 1], t[good], points[good, i, d])
    return out
