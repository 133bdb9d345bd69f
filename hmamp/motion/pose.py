"""BlazePose (MediaPipe) body keypoints, run in the pose environment that ``make pose`` builds.

hmamp pins numpy 2; the mediapipe wheel that ships the BlazePose models (0.10.21) needs numpy<2.
So the model runs in a child process under its own Python (``.venv-pose`` beside the checkout, or
``$HMAMP_POSE_PYTHON``), fed frames over a pipe (:mod:`hmamp.motion.pose_worker`); nothing is
downloaded. ``--pose-model`` still takes a user's own ``pose_landmarker_*.task`` file, which the
same worker runs with MediaPipe's Tasks API.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hmamp.errors import UserError

BODY_ROLES = ("hip", "shoulder", "elbow", "wrist", "hand")


@dataclass
class PoseFrame:
    """Body keypoints of one frame, per candidate side (``sides``), in ``BODY_ROLES`` order."""

    sides: tuple[str, ...]
    image_xy: np.ndarray  # (S, 5, 2) px
    visibility: np.ndarray  # (S, 5) in [0, 1]; 0 = not found
    world_xyz: np.ndarray | None = None  # (S, 5, 3) m, MediaPipe's hip-centred world frame

POSE_PYTHON_ENV = "HMAMP_POSE_PYTHON"
POSE_MODEL_ENV = "HMAMP_POSE_MODEL"
WORKER = Path(__file__).with_name("pose_worker.py")
# MediaPipe Pose landmark indices per side: hip, shoulder, elbow, wrist, index finger (the hand).
MEDIAPIPE_LANDMARKS = {"left": (23, 11, 13, 15, 19), "right": (24, 12, 14, 16, 20)}


def default_pose_python() -> Path:
    """``.venv-pose/bin/python`` in the checkout that holds this package (``make pose`` makes it)."""
    return Path(__file__).resolve().parents[2] / ".venv-pose" / "bin" / "python"


def resolve_pose_python() -> Path:
    chosen = os.environ.get(POSE_PYTHON_ENV)
    p = Path(chosen) if chosen else default_pose_python()
    if not p.is_file():
        where = f"{POSE_PYTHON_ENV}={p}" if chosen else str(p)
        raise UserError("BlazePose runs in its own environment (its mediapipe needs numpy<2), which is not "
                        f"there: run 'make pose' in the hmamp checkout, or set {POSE_PYTHON_ENV} to a Python "
                        "with mediapipe==0.10.21", where)
    return p


def resolve_pose_model(path: str | os.PathLike | None) -> Path | None:
    """A user's Pose Landmarker ``.task`` file (``path``, else $HMAMP_POSE_MODEL), or None for the
    BlazePose model inside the pose environment's mediapipe wheel."""
    chosen = path or os.environ.get(POSE_MODEL_ENV)
    if not chosen:
        return None
    p = Path(chosen)
    if not p.is_file():
        raise UserError("pose model file not found (leave out --pose-model to use the BlazePose model "
                        "that the pose environment ships)", f"{'--pose-model' if path else POSE_MODEL_ENV}={p}")
    return p


class MediaPipePoseDetector:
    """MediaPipe BlazePose, one person, frames in order (video mode: it tracks between frames).

    Returns both arms (``sides = ("right", "left")``, the person's own right and left); the tool
    arm is chosen afterwards (:func:`hmamp.motion.video.choose_side`).
    """

    sides = ("right", "left")

    def __init__(self, model_path: str | os.PathLike | None = None, min_confidence: float = 0.5) -> None:
        self.model = resolve_pose_model(model_path)
        self.python = resolve_pose_python()
        self.min_confidence = min_confidence
        self.backend = ""
        self._proc: subprocess.Popen | None = None
        self._size: tuple[int, int] | None = None
        self._log = tempfile.TemporaryFile()  # the worker's stderr (TensorFlow Lite chatter), for errors

    def _start(self, w: int, h: int) -> None:
        self._proc = subprocess.Popen([str(self.python), str(WORKER)], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=self._log)
        self._size = (w, h)
        head = {"width": w, "height": h, "model": str(self.model) if self.model else None,
                "min_confidence": self.min_confidence}
        reply = self._ask((json.dumps(head) + "\n").encode())
        if "error" in reply:
            self.close()
            where = str(self.model) if self.model else str(self.python)
            raise UserError(f"cannot start the pose model: {reply['error']}", where)
        self.backend = reply["ready"]

    def _ask(self, data: bytes) -> dict:
        assert self._proc is not None and self._proc.stdin and self._proc.stdout
        try:
            self._proc.stdin.write(data)
            self._proc.stdin.flush()
            line = self._proc.stdout.readline()
        except BrokenPipeError:
            line = b""
        if not line:
            self._log.seek(0)
            tail = self._log.read().decode(errors="replace").strip().splitlines()[-1:] or ["no message"]
            self.close()
            raise UserError(f"the pose worker stopped: {tail[0]}", str(self.python))
        return json.loads(line)

    def detect(self, frame: np.ndarray, timestamp_ms: int):
        """Body keypoints in ``frame`` (BGR uint8), or None if no person is found."""
        h, w = frame.shape[:2]
        if self._proc is None:
            self._start(w, h)
        elif self._size != (w, h):
            raise ValueError(f"frame size changed from {self._size} to {(w, h)}")
        reply = self._ask(struct.pack("<q", int(timestamp_ms)) + np.ascontiguousarray(frame, np.uint8).tobytes())
        if reply["xy"] is None:
            return None
        xy_all, vis_all = np.array(reply["xy"]), np.array(reply["vis"])
        world = np.array(reply["world"]) if reply.get("world") is not None else None
        xy = np.empty((2, len(BODY_ROLES), 2))
        vis = np.empty((2, len(BODY_ROLES)))
        wxyz = np.full((2, len(BODY_ROLES), 3), np.nan)
        for s, side in enumerate(self.sides):
            idx = list(MEDIAPIPE_LANDMARKS[side])
            xy[s], vis[s] = xy_all[idx], vis_all[idx]
            if world is not None:
                wxyz[s] = world[idx]
        return PoseFrame(self.sides, xy, vis, wxyz if world is not None else None)

    def close(self) -> None:
        if self._proc is not None:
            proc, self._proc = self._proc, None
            try:
                proc.stdin.close()
            except OSError:
                pass
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
