"""Gaps in tracked points: runs of lost frames, short ones interpolated, long ones refused."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from hmamp.errors import UserError


def lost_runs(lost: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True in a ``(T,)`` bool array as inclusive ``(first, last)`` frame pairs."""
    lost = np.asarray(lost, bool)
    edges = np.diff(np.concatenate([[0], lost.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), stops.tolist()))


def frames_text(runs: Sequence[tuple[int, int]]) -> str:
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs)


@dataclass
class GapReport:
    start: int  # first frame kept
    stop: int  # one past the last frame kept
    interpolated: dict[str, list[tuple[int, int]]] = field(default_factory=dict)  # name -> runs filled
    cut: dict[str, list[tuple[int, int]]] = field(default_factory=dict)  # name -> runs at the ends, cut off


def fill_gaps(points: np.ndarray, names: Sequence[str], max_gap: int, min_frames: int = 5,
              where: str = "") -> tuple[np.ndarray, GapReport]:
    """Interpolate short gaps of ``points (T, N, D)`` (NaN = lost) and trim gaps at the ends.

    A gap inside the video of at most ``max_gap`` frames is filled linearly; a longer one is a
    UserError naming the point and frames. Gaps touching the first or last frame end the clip
    there (nothing to interpolate from). Returns the kept frames ``[start, stop)`` and a report.
    """
    pts = np.array(points, dtype=np.float64)
    t_all = np.arange(pts.shape[0])
    lost = ~np.isfinite(pts).all(axis=-1)
    start, stop = 0, pts.shape[0]
    report = GapReport(0, 0)
    for i, name in enumerate(names):
        runs = lost_runs(lost[:, i])
        for a, b in runs:
            if a == 0:
                start = max(start, b + 1)
                report.cut.setdefault(name, []).append((a, b))
            elif b == len(t_all) - 1:
                stop = min(stop, a)
                report.cut.setdefault(name, []).append((a, b))
    if stop - start < min_frames:
        bad = [f"{n!r} lost in frames {frames_text(r)}" for n, r in report.cut.items()]
        raise UserError(f"too few frames tracked ({max(stop - start, 0)} of {pts.shape[0]}): "
                        + "; ".join(bad) + "; is the person/tool visible at the marked points?", where)
    for i, name in enumerate(names):
        runs = [(a, b) for a, b in lost_runs(lost[start:stop, i])]
        long_runs = [(a + start, b + start) for a, b in runs if b - a + 1 > max_gap]
        if long_runs:
            raise UserError(f"tracking of {name!r} lost for more than {max_gap} frames in frames "
                            f"{frames_text(long_runs)}; cut the video before that, or raise --max-gap", where)
        if runs:
            report.interpolated[name] = [(a + start, b + start) for a, b in runs]
            good = ~lost[:, i]
            for d in range(pts.shape[2]):
                pts[~good, i, d] = np.interp(t_all[~good], t_all[good], pts[good, i, d])
    report.start, report.stop = start, stop
    return pts[start:stop], report
