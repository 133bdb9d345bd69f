"""BlazePose for real: the model inside the pose environment's mediapipe wheel, on real photographs.

The photographs come from scikit-image's wheel (``skimage.data.camera``: a man at a camera on a
tripod, 512x512 grey). The pose environment is built by ``make pose`` (``make test`` depends on it).
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from skimage import data

from hmamp.cli import main
from hmamp.errors import UserError
from hmamp.motion.pose import MediaPipePoseDetector, default_pose_python
from hmamp.motion.video import extract, iter_frames, video_writer

pytestmark = pytest.mark.skipif(not default_pose_python().is_file(), reason="no pose environment: run 'make pose'")


def person_mask(grey: np.ndarray) -> np.ndarray:
    """The cameraman's dark coat, hair and gloves as one blob (bool, same shape)."""
    m = cv2.morphologyEx((grey < 50).astype(np.uint8), cv2.MORPH_CLOSE, np.ones((15, 15), np.uint8))
    m = cv2.dilate(m, np.ones((11, 11), np.uint8))
    _, lab, stats, _ = cv2.connectedComponentsWithStats(m)
    return lab == 1 + np.argmax(stats[1:, cv2.CC_STAT_AREA])


def test_blazepose_finds_the_arm_on_a_photograph():
    grey = data.camera()
    mask = person_mask(grey)
    assert not mask[60, 450] and not mask[450, 300]  # sky and grass are not the person
    det = MediaPipePoseDetector()
    try:
        pose = det.detect(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), 0)
    finally:
        det.close()
    assert "pose_landmark_full.tflite" in det.backend
    assert pose is not None and pose.sides == ("right", "left")
    side = int(np.argmax(pose.visibility[:, 1:4].mean(axis=1)))  # the arm nearer the camera
    for k, role in ((1, "shoulder"), (2, "elbow"), (3, "wrist")):
        x, y = np.round(pose.image_xy[side, k]).astype(int)
        assert pose.visibility[side, k] > 0.5, role
        assert 0 <= x < 512 and 0 <= y < 512 and mask[y, x], (role, x, y)
    sh, el = pose.image_xy[side, 1], pose.image_xy[side, 2]
    assert el[1] > sh[1] + 50  # the elbow hangs well below the shoulder
    assert pose.world_xyz is not None and np.isfinite(pose.world_xyz).all()


def pan_video(path, frames: int = 16, step=(3.0, 1.5), size=(400, 400)):
    """A camera pan over the photograph: frame t is the window at ``t * step`` px."""
    grey = cv2.cvtColor(data.camera(), cv2.COLOR_GRAY2BGR)
    w, h = size
    with video_writer(path, size, 30.0) as send:
        for t in range(frames):
            x, y = 20 + step[0] * t, 20 + step[1] * t
            m = np.float32([[1, 0, -x], [0, 1, -y]])
            send(cv2.warpAffine(grey, m, (w, h), flags=cv2.INTER_LINEAR))
    return np.array(step)


def camera_corners(video) -> np.ndarray:
    """Tool points: the four strongest corners on the camera and tripod in the first frame (they
    move with the picture, so they are one rigid body)."""
    first = cv2.cvtColor(next(iter_frames(video)), cv2.COLOR_BGR2GRAY)
    box = np.zeros_like(first)
    box[130:430, 240:380] = 255
    return cv2.goodFeaturesToTrack(first, 4, 0.01, 25, mask=box).reshape(4, 2).astype(float)


def test_extract_with_blazepose_end_to_end(tmp_path, capsys):
    video = tmp_path / "pan.mp4"
    step = pan_video(video)
    tool = camera_corners(video)
    out, rep = tmp_path / "clip.json", tmp_path / "rep.json"
    tool_arg = ";".join(f"{x:g},{y:g}" for x, y in tool)
    rc = main(["motion", "extract", str(video), "--pose", "mediapipe", "--tool-points", tool_arg,
               "--no-crop", "--max-gap", "0", "--out", str(out), "--json", str(rep)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    r = json.loads(rep.read_text())
    assert r["pose"] == "MediaPipePoseDetector" and r["frames"] == 16 and r["lost_frames"] == {}
    res = extract(video, tool, MediaPipePoseDetector(), progress=False, crop=False)
    kp = res.keypoints_px
    # back in the photograph's own pixels, the arm's landmarks stay on the person in every frame
    offset = 20 + np.arange(16)[:, None] * step
    mask = person_mask(data.camera())
    for k, role in ((1, "shoulder"), (2, "elbow"), (3, "wrist")):
        x, y = np.round(kp[:, k] + offset).astype(int).T
        assert mask[y, x].all(), (role, res.report["side"], np.flatnonzero(~mask[y, x]))
    assert np.abs(kp[:, 4:] + offset[:, None] - (tool + 20)).max() < 1.0  # the tool points follow the pan


def test_own_task_file_is_used_and_a_bad_one_is_one_line(tmp_path, capsys):
    bad = tmp_path / "pose_landmarker_full.task"
    bad.write_bytes(b"not a model")
    det = MediaPipePoseDetector(bad)
    with pytest.raises(UserError, match="cannot start the pose model"):
        det.detect(np.zeros((64, 64, 3), np.uint8), 0)
    video = tmp_path / "v.mp4"
    pan_video(video, frames=3)
    rc = main(["motion", "extract", str(video), "--pose", "mediapipe", "--pose-model", str(bad),
               "--tool-points", ";".join(f"{x:g},{y:g}" for x, y in camera_corners(video))])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err[-1].startswith("hmamp: error: cannot start the pose model"), err


def test_missing_pose_environment_is_one_line(monkeypatch, tmp_path):
    monkeypatch.setenv("HMAMP_POSE_PYTHON", str(tmp_path / "nope" / "python"))
    with pytest.raises(UserError, match="make pose"):
        MediaPipePoseDetector()
