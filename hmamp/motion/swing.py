"""Where the swing is in a video's tool track, and the rule that a clip never covers less of it.

The swing runs from where the wind-up starts (the tool head first moves faster than
``MOVING_FRACTION`` of its peak speed) to where the strike lands (the last such frame). It is
looked for in the longest stretch of frames where the tool was seen (or filled within
``--max-gap``); a stretch of lost frames next to a frame where the head is still moving means
the swing went on unseen: that is an error naming the lost frames, never a shorter clip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmamp.errors import UserError
from hmamp.motion.gaps import frames_text, lost_runs

MOVING_FRACTION = 0.1  # of the peak head speed: faster is "moving"
PAD_S = 0.05  # s of still frames kept each side of the swing


@dataclass
class Swing:
    """The swing found in a track: frame indices into the whole video."""

    start: int  # first frame of the wind-up
    strike: int  # last frame of the strike
    seen: tuple[int, int]  # [first, last + 1) of the stretch of frames it was found in
    why: str  # how start and strike were found, for the report

    def crop(self, fps: float) -> tuple[int, int]:
        """``[start, stop)``: the swing with ``PAD_S`` of still frames each side, within ``seen``."""
        pad = int(round(PAD_S * fps))
        return max(self.seen[0], self.start - pad), min(self.seen[1], self.strike + 1 + pad)


def speed(path: np.ndarray, fps: float) -> np.ndarray:
    """``(T,)`` speed of a ``(T, 2)`` path (units per second; central differences)."""
    return np.linalg.norm(np.gradient(np.asarray(path, dtype=np.float64), axis=0), axis=-1) * fps


def find_swing(head: np.ndarray, lost: np.ndarray, fps: float, tool_length: float, max_gap: int,
               where: str = "") -> Swing:
    """The swing in the head's path ``head (T, 2)`` px; ``lost (T,)``: frames with no tool (NaN there).

    ``tool_length`` px (grasp to head on the first frame): a head that never moves that far in
    the frames seen made no swing. Raises a UserError naming the lost frames when the tool was
    lost while the swing went on (or no swing was seen next to lost frames).
    """
    n = len(head)
    lost = np.asarray(lost, bool)
    runs = lost_runs(lost)
    seen_runs = lost_runs(~lost)
    if not seen_runs:
        raise UserError("the tool was not found in any frame", where)

    def fail(why: str) -> UserError:
        return UserError(f"the tool was lost in frames {frames_text(runs)} ({why}; longest gap filled: "
                         f"--max-gap {max_gap} frames); film in slow motion, mark the tool, or cut the video", where)

    a, b = max(seen_runs, key=lambda r: float(np.ptp(head[r[0]:r[1] + 1], axis=0).max()))
    b += 1
    path = head[a:b]
    v = speed(path, fps) if b - a > 1 else np.zeros(1)
    # moving at a frame next to lost ones: faster than a tenth of the peak and than 1 px a frame
    # (a still head's tracking jitter)
    fast = max(MOVING_FRACTION * float(v.max()), fps)
    if a > 0 and v[0] > fast:
        raise fail(f"the head was already moving at frame {a}, the first one seen after them")
    if b < n and v[-1] > fast:
        raise fail(f"the head was still moving at frame {b - 1}, the last one seen before them")
    travel = float(np.linalg.norm(path - path[0], axis=1).max())
    if travel < tool_length:
        if runs:
            raise fail(f"the head moved at most {travel:.0f} px in frames {a}-{b - 1} where it was seen, "
                       f"less than the tool's length ({tool_length:.0f} px): the swing was not seen")
        return Swing(a, b - 1, (a, b), "no swing: the head moves less than the tool's length; all frames kept")
    moving = np.flatnonzero(v > MOVING_FRACTION * v.max())
    start, strike = a + int(moving[0]), a + int(moving[-1])
    why = (f"wind-up starts at frame {start} and the strike lands at frame {strike}: the first and last "
           f"frames where the head moves faster than {100 * MOVING_FRACTION:g} % of its peak "
           f"({v.max():.0f} px/s)")
    if runs:
        why += f"; frames {frames_text(runs)} (tool lost) are outside the swing"
    return Swing(start, strike, (a, b), why)
