"""Reference clips in the authors' ``*_IMG2ARM.json`` format: load, validate, save.

A file holds ``Name, MotionWeight, FrameDuration (s), MotionLength (s), ImageWidth, ImageHeight,
Base, DataF`` (column names) and ``Frames`` (one row per frame). Position columns
``pos_<role>_<x|y|z>`` (m, robot frame) are found by role, not by exact name: the published files
spell ``pos_graps_z``, other tools name their points ``pos_hammerfunction_*`` or ``pos_pan*``.
``ang_*`` columns (angles / pi) are optional on load and recomputed from positions on save.
``MotionLength`` is ``frames * FrameDuration`` (what the published files hold).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from hmamp.errors import UserError
from hmamp.fileio import write_json
from hmamp.motion.features import angle_between, strike_plane_rotation

ROLES = ("hip", "shoulder", "elbow", "wrist", "grasp", "handle", "mid", "function")
HIP, SHOULDER, ELBOW, WRIST, GRASP, HANDLE, MID, FUNCTION = range(len(ROLES))
FEATURE_ROLE_INDEX = (HIP, ELBOW, WRIST, GRASP, HANDLE, MID, FUNCTION)  # -> features.FEATURE_ROLES

# Names a column body may have for each role (lower case, without '_' and '-').
ROLE_SYNONYMS: dict[str, tuple[str, ...]] = {
    "hip": ("hip",),
    "shoulder": ("shoulder", "shldr"),
    "elbow": ("elbow", "elb"),
    "wrist": ("wrist", "wrt"),
    "grasp": ("grasp", "graps", "grip", "grasppoint"),
    "handle": ("handle",),
    "mid": ("mid", "middle", "aux", "auxiliary"),
    "function": ("function", "functionpoint", "head", "face", "tip", "pan", "blade"),
}
# Tool words that may prefix a tool-point name: pos_hammerhandle_x, pos_toolmid_x, pos_panface_x.
TOOL_PREFIXES = ("hammer", "tool", "pan", "object", "obj")

# What save_clip writes: the authors' column names (without their typo pos_graps_z).
POSITION_COLUMNS = [
    f"pos_{body}_{axis}"
    for body in ("hip", "shoulder", "elbow", "wrist", "grasp", "hammerhandle", "hammermid", "hammerhead")
    for axis in "xyz"
]
ANGLE_COLUMNS = [
    "ang_HipElb_x", "ang_HipElb_y", "ang_HipElb_z", "ang_ElbWrt_x", "ang_ElbWrt_z",
    "ang_hammer_x", "ang_hammer_z", "ang_hammerHandleMid_elbWrt", "ang_elbWrt_hipElb",
]
REQUIRED_KEYS = ("FrameDuration", "MotionLength", "DataF", "Frames")
# m: the Gen3 home pose holds the hammer head this high above the nail head (tests/test_evaluate.py
# checks it); where an arm from home can first meet a clip (``Clip.from_upswing_height``)
ARM_START_HEIGHT = 0.275
MIN_FRAMES = 3

_DATA_DIR = Path(__file__).resolve().parents[1] / "data"


@dataclass
class Clip:
    """One reference clip: keypoint positions over time in the robot frame."""

    name: str
    frame_duration: float  # s
    keypoints: np.ndarray  # (T, 8, 3) float64, m, ROLES order
    weight: float = 1.0  # MotionWeight: relative sampling weight
    image_size: tuple[int, int] = (0, 0)  # (width, height) px of the source video
    base: str = "world based"

    def __post_init__(self) -> None:
        self.keypoints = np.asarray(self.keypoints, dtype=np.float64)
        if self.keypoints.ndim != 3 or self.keypoints.shape[1:] != (len(ROLES), 3):
            raise ValueError(f"keypoints must have shape (T, {len(ROLES)}, 3), got {self.keypoints.shape}")

    @property
    def num_frames(self) -> int:
        return int(self.keypoints.shape[0])

    @property
    def duration(self) -> float:
        """MotionLength, s: ``num_frames * frame_duration`` (the published files' rule)."""
        return self.num_frames * self.frame_duration

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_duration

    def feature_keypoints(self) -> np.ndarray:
        """``(T, 7, 3)`` positions in ``features.FEATURE_ROLES`` order (pivot = hip, head = function)."""
        return self.keypoints[:, FEATURE_ROLE_INDEX, :]

    def strike_frame(self) -> int:
        """Index of the strike: the lowest hammer head after the top of the wind-up.

        (A clip may start with the head as low as at the strike; the top of the swing separates them.)
        """
        z = self.keypoints[:, FUNCTION, 2]
        top = int(np.argmax(z))
        return top + int(np.argmin(z[top:]))

    def from_upswing_height(self, height: float) -> Clip:
        """The clip from the frame where the head, rising to the top of the wind-up, first stands
        ``height`` m above the strike point (the top itself if it never rises that high).

        A person may start with the hammer resting on the nail; an arm that starts higher (the
        Gen3's home pose holds the head :data:`ARM_START_HEIGHT` above the nail) can only meet the clip from there.
        ``height <= 0`` keeps the whole clip.
        """
        if height <= 0:
            return self
        z = self.keypoints[:, FUNCTION, 2]
        top, strike = int(np.argmax(z)), self.strike_frame()
        reached = np.flatnonzero(z[: top + 1] - z[strike] >= height)
        start = min(int(reached[0]) if len(reached) else top, self.num_frames - MIN_FRAMES)
        return replace(self, keypoints=self.keypoints[start:])

    def head_path_to_strike(self) -> np.ndarray:
        """``(K, 3)`` head path from the first frame to the strike, m, relative to the head at the
        strike, in the strike-plane frame (yaw so that the strike point lies on +x from the hip)."""
        k = self.strike_frame()
        head = self.keypoints[: k + 1, FUNCTION, :]
        rot = strike_plane_rotation(self.keypoints[k, HIP], head[-1])
        return (head - head[-1]) @ rot.T


    def angle_path_to_strike(self) -> np.ndarray:
        """``(K, 9)`` the authors' 9 arm and tool angles (rad, :func:`authors_angles` times pi)
        from the first frame to the strike, in the strike-plane frame of :meth:`head_path_to_strike`."""
        k = self.strike_frame()
        rot = strike_plane_rotation(self.keypoints[k, HIP], self.keypoints[k, FUNCTION])
        return authors_angles(self.keypoints[: k + 1] @ rot.T) * math.pi


def peak_speed(clip: Clip) -> float:
    """The tool head's (function point's) fastest speed in the clip, m/s (central differences)."""
    kp = clip.keypoints[:, FUNCTION]
    if len(kp) < 2:
        return 0.0
    return float(np.linalg.norm(np.gradient(kp, axis=0), axis=-1).max() * clip.fps)


def robot_clip_keypoints(keypoints: np.ndarray) -> np.ndarray:
    """The robot's 7 feature keypoints ``(..., 7, 3)`` (pivot, elbow, wrist, grasp, handle, mid,
    head) in the 8 roles of a clip (the joint-2 pivot serves as hip and shoulder)."""
    kp = np.asarray(keypoints)
    return np.concatenate([kp[..., :1, :], kp], axis=-2)


def authors_angles(keypoints: np.ndarray) -> np.ndarray:
    """The authors' 9 ``ang_*`` columns (angle / pi) from ``(..., 8, 3)`` positions, in ANGLE_COLUMNS order."""
    kp = np.asarray(keypoints, dtype=np.float64)
    upper = kp[..., ELBOW, :] - kp[..., HIP, :]
    fore = kp[..., WRIST, :] - kp[..., ELBOW, :]
    tool = kp[..., MID, :] - kp[..., HANDLE, :]
    ex, ey, ez = np.eye(3)
    cols = [
        angle_between(upper, ex), angle_between(upper, ey), angle_between(upper, ez),
        angle_between(fore, ex), angle_between(fore, ez),
        angle_between(tool, ex), angle_between(tool, ez),
        angle_between(tool, fore), angle_between(fore, upper),
    ]
    return np.stack(cols, axis=-1) / math.pi


def role_of_column(name: str) -> tuple[int, int] | None:
    """``(role index, axis index)`` of a position column name, or None if it names no role."""
    m = re.fullmatch(r"pos_(.+)_([xyz])", name.strip().lower())
    if m is None:
        return None
    body = re.sub(r"[_\-\s]", "", m.group(1))
    axis = "xyz".index(m.group(2))
    candidates = [body] + [body[len(p):] for p in TOOL_PREFIXES if body.startswith(p) and len(body) > len(p)]
    for cand in candidates:
        for role, names in ROLE_SYNONYMS.items():
            if cand in names:
                return ROLES.index(role), axis
    return None


def _column_map(data_f: list[str], where: str) -> np.ndarray:
    """Column index of each (role, axis): ``(8, 3)`` int."""
    index = np.full((len(ROLES), 3), -1, dtype=np.int64)
    for col, name in enumerate(data_f):
        found = role_of_column(name)
        if found is None:
            continue
        role, axis = found
        if index[role, axis] >= 0:
            other = data_f[index[role, axis]]
            raise UserError(f"columns {other!r} and {name!r} both give the {ROLES[role]} {'xyz'[axis]} position", where)
        index[role, axis] = col
    for role in range(len(ROLES)):
        for axis in range(3):
            if index[role, axis] < 0:
                raise UserError(f"DataF has no column for the {ROLES[role]} {'xyz'[axis]} position "
                                f"(e.g. pos_{ROLES[role]}_{'xyz'[axis]})", where)
    return index


def _number(doc: dict[str, Any], key: str, where: str) -> float:
    v = doc[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UserError(f"{key} must be a number, got {v!r}", where)
    if not math.isfinite(v):
        raise UserError(f"{key} must be finite, got {v!r}", where)
    return float(v)


def load_clip(path: str | Path) -> Clip:
    """Read and validate one clip file; any problem raises UserError(reason, path)."""
    p = Path(path)
    where = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError("clip file not found", where) from None
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"cannot read clip file: {e}", where) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise UserError(f"invalid JSON: {e.msg} at line {e.lineno} column {e.colno}", where) from None
    if not isinstance(doc, dict):
        raise UserError("a clip file must hold a JSON object", where)
    missing = [k for k in REQUIRED_KEYS if k not in doc]
    if missing:
        raise UserError(f"missing key(s) {', '.join(missing)}", where)

    frame_duration = _number(doc, "FrameDuration", where)
    if frame_duration <= 0:
        raise UserError(f"FrameDuration must be positive, got {frame_duration}", where)
    motion_length = _number(doc, "MotionLength", where)
    weight = _number(doc, "MotionWeight", where) if "MotionWeight" in doc else 1.0
    if weight < 0:
        raise UserError(f"MotionWeight must be >= 0, got {weight}", where)

    data_f = doc["DataF"]
    if not isinstance(data_f, list) or not all(isinstance(c, str) for c in data_f):
        raise UserError("DataF must be a list of column names", where)
    columns = _column_map(data_f, where)

    frames = doc["Frames"]
    if not isinstance(frames, list):
        raise UserError("Frames must be a list of rows", where)
    if len(frames) < MIN_FRAMES:
        raise UserError(f"a clip needs at least {MIN_FRAMES} frames, got {len(frames)}", where)
    for i, row in enumerate(frames):
        if not isinstance(row, list) or len(row) != len(data_f):
            n = len(row) if isinstance(row, list) else type(row).__name__
            raise UserError(f"frame {i} has {n} values, DataF names {len(data_f)}", where)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row):
            raise UserError(f"frame {i} holds a value that is not a number", where)
    table = np.asarray(frames, dtype=np.float64)
    bad = ~np.isfinite(table)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise UserError(f"frame {i} column {data_f[j]!r} is {table[i, j]} (NaN/inf)", where)

    expected = len(frames) * frame_duration
    if abs(motion_length - expected) > 0.5 * frame_duration:
        raise UserError(f"MotionLength {motion_length:g} s disagrees with {len(frames)} frames x "
                        f"{frame_duration:g} s = {expected:g} s", where)

    width, height = doc.get("ImageWidth", 0), doc.get("ImageHeight", 0)
    sizes_ok = all(isinstance(v, (int, float)) and math.isfinite(v) for v in (width, height))
    image_size = (int(width), int(height)) if sizes_ok else (0, 0)
    return Clip(
        name=str(doc.get("Name", p.stem)),
        frame_duration=frame_duration,
        keypoints=table[:, columns],
        weight=weight,
        image_size=image_size,
        base=str(doc.get("Base", "world based")),
    )


def clip_paths(paths: Iterable[str | Path]) -> list[Path]:
    """Expand clip paths: a folder stands for its ``*.json`` files (sorted)."""
    out: list[Path] = []
    for path in paths:
        p = Path(path)
        if p.is_dir():
            found = sorted(p.glob("*.json"))
            if not found:
                raise UserError("folder holds no *.json clips", str(p))
            out.extend(found)
        elif p.exists():
            out.append(p)
        else:
            raise UserError("clip file not found", str(p))
    if not out:
        raise UserError("no motion clips given", "--motions")
    return out


def load_clips(paths: Iterable[str | Path]) -> list[Clip]:
    """Load every clip of ``paths`` (files or folders of ``*.json``); stops at the first bad one."""
    return [load_clip(p) for p in clip_paths(paths)]


def reference_clips(paths: Iterable[str | Path], upswing_height: float = 0.0) -> list[Clip]:
    """The clips of ``paths`` (the built-in one if none), each from ``upswing_height`` m on
    (:meth:`Clip.from_upswing_height`): the reference motion of training."""
    paths = list(paths)
    return [c.from_upswing_height(upswing_height) for c in load_clips(paths or default_motion_paths())]


def clip_to_dict(clip: Clip) -> dict[str, Any]:
    """The clip as the authors' JSON document (positions + 9 angle columns recomputed)."""
    kp = clip.keypoints
    rows = np.concatenate([kp.reshape(clip.num_frames, -1), authors_angles(kp)], axis=1)
    return {
        "Name": clip.name,
        "MotionWeight": float(clip.weight),
        "FrameDuration": float(clip.frame_duration),
        "MotionLength": clip.duration,
        "ImageWidth": int(clip.image_size[0]),
        "ImageHeight": int(clip.image_size[1]),
        "Base": clip.base,
        "DataF": POSITION_COLUMNS + ANGLE_COLUMNS,
        "Frames": rows.tolist(),
    }


def save_clip(clip: Clip, path: str | Path) -> None:
    """Write ``clip`` in the authors' format, atomically."""
    if not np.isfinite(clip.keypoints).all():
        raise UserError("clip holds NaN/inf positions", clip.name)
    write_json(path, clip_to_dict(clip))


def default_motion_paths() -> list[Path]:
    """The built-in reference clip(s) shipped in ``hmamp/data``."""
    return [_DATA_DIR / "synthetic_hammering.json"]
