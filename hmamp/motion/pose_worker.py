"""BlazePose in its own Python: the worker that :class:`hmamp.motion.pose.MediaPipePoseDetector` runs.

mediapipe 0.10.21 is the last release whose wheel carries the BlazePose models (the legacy
``solutions.pose`` API runs ``pose_detection.tflite`` and ``pose_landmark_full.tflite`` from inside
the package, offline), and it needs ``numpy<2``; hmamp needs numpy 2. So this file runs under the
separate environment that ``make pose`` builds (``.venv-pose``) and imports nothing from hmamp.

Protocol (binary pipes): one JSON line in (``{"width", "height", "model", "min_confidence"}``;
``model`` None = the wheel's own BlazePose full), one JSON line out (``{"ready": backend}`` or
``{"error": text}``); then per frame in: 8 bytes little-endian int64 timestamp (ms) + height *
width * 3 bytes BGR; out: one JSON line ``{"xy": [[x px, y px] * 33], "vis": [33], "world":
[[x, y, z] m * 33]}`` or ``{"xy": null}`` when no person is found. End of input ends the worker.
"""

from __future__ import annotations

import json
import struct
import sys


def _landmarker(model: str | None, conf: float):
    """``detect(rgb, ms) -> (landmarks, world landmarks) or None`` and a description."""
    import mediapipe as mp

    if model is None:
        pose = mp.solutions.pose.Pose(static_image_mode=False, model_complexity=1, smooth_landmarks=True,
                                      min_detection_confidence=conf, min_tracking_confidence=conf)

        def detect(rgb, ms):
            r = pose.process(rgb)
            if r.pose_landmarks is None:
                return None
            return r.pose_landmarks.landmark, r.pose_world_landmarks.landmark if r.pose_world_landmarks else None

        return detect, "mediapipe 0.10.21 solutions.pose, the wheel's pose_landmark_full.tflite"
    from mediapipe.tasks.python import BaseOptions, vision

    options = vision.PoseLandmarkerOptions(
        base_options=BaseOptions(model_asset_path=model), running_mode=vision.RunningMode.VIDEO, num_poses=1,
        min_pose_detection_confidence=conf, min_pose_presence_confidence=conf, min_tracking_confidence=conf)
    landmarker = vision.PoseLandmarker.create_from_options(options)

    def detect_task(rgb, ms):
        r = landmarker.detect_for_video(mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb), ms)
        if not r.pose_landmarks:
            return None
        return r.pose_landmarks[0], r.pose_world_landmarks[0] if r.pose_world_landmarks else None

    return detect_task, f"mediapipe Pose Landmarker task {model}"


def main() -> int:
    inp, out = sys.stdin.buffer, sys.stdout.buffer

    def say(obj) -> None:
        out.write((json.dumps(obj) + "\n").encode())
        out.flush()

    head = json.loads(inp.readline())
    w, h = int(head["width"]), int(head["height"])
    try:
        import numpy as np

        detect, backend = _landmarker(head.get("model"), float(head.get("min_confidence", 0.5)))
    except Exception as e:  # reported to the parent as one line; it turns it into a UserError
        say({"error": f"{type(e).__name__}: {e}"})
        return 1
    say({"ready": backend})
    size = w * h * 3
    last = -1
    while True:
        stamp = inp.read(8)
        if len(stamp) < 8:
            return 0
        buf = inp.read(size)
        if len(buf) < size:
            return 0
        ms = max(struct.unpack("<q", stamp)[0], last + 1)  # VIDEO mode needs increasing timestamps
        last = ms
        rgb = np.ascontiguousarray(np.frombuffer(buf, np.uint8).reshape(h, w, 3)[:, :, ::-1])
        found = detect(rgb, ms)
        if found is None:
            say({"xy": None})
            continue
        marks, world = found
        say({"xy": [[m.x * w, m.y * h] for m in marks],
             "vis": [float(m.visibility) if m.visibility is not None else 1.0 for m in marks],
             "world": [[m.x, m.y, m.z] for m in world] if world is not None else None})


if __name__ == "__main__":
    sys.exit(main())
