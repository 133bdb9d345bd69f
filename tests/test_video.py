"""Video -> clip: tracking accuracy, lost-track detection, retargeting, the `motion extract` CLI.

All videos are rendered here (hmamp.motion.synthetic_video) with known keypoint paths.
"""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from hmamp.cli import main
from hmamp.errors import UserError
from hmamp.motion.clip import FEATURE_ROLE_INDEX, ROLES, load_clip
from hmamp.motion.features import amp_features
from hmamp.motion.retarget import GEN3_PIVOT_HEIGHT, GEN3_UPPER_ARM, action_span, direct_mapping, point_speed
from hmamp.motion.pick import fmt_points
from hmamp.motion.synthetic_video import HARD_VIDEO, keypoint_paths, render_video
from hmamp.motion.tracking import TrackerParams, fill_gaps, lost_runs, track_frames
from hmamp.motion.video import (
    PointsPoseDetector,
    extract,
    iter_frames,
    parse_points,
    video_writer,
)

OCCLUDED = tuple(range(30, 33))  # 3 frames: a short gap, interpolated


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    d = tmp_path_factory.mktemp("videos")
    return {
        "clean": render_video(d / "clean.mp4"),
        "occluded": render_video(d / "occluded.mp4", occlude=OCCLUDED),
        "long_gap": render_video(d / "long_gap.mp4", occlude=range(14, 26)),
        "left": render_video(d / "left.mp4", facing="left"),
        "hard": render_video(d / "hard.mp4", **HARD_VIDEO),
    }


def truth_in_clip(video, report: dict, facing: str = "right") -> np.ndarray:
    """The ground-truth keypoints (px) at the clip's frames: the clip starts at the crop and is
    resampled from the video's rate to the clip's (real time)."""
    n = report["clip_frames"]
    times = report["crop"][0] + np.arange(n) * report["fps"] / report["clip_fps"]
    return keypoint_paths(video.num_frames, video.size, facing, times=times)


def track(video, params=None):
    frames = list(iter_frames(video.path))
    assert len(frames) == video.num_frames
    return track_frames(frames, video.keypoints[0], ROLES, groups=[[4, 5, 6, 7]], params=params)


def test_hard_video_tool_points_are_right_or_reported_lost(videos):
    """Identical checker markers 15 px apart, look-alikes between them, lines through them, motion
    blur, a 32 px/frame strike and the head hidden for two frames: a tool point reported tracked
    is within 2 px of the truth."""
    v = videos["hard"]
    assert v.max_speed() > 30
    tool = slice(4, 8)
    old = track(v, TrackerParams(rigid_check=False))
    err_old = np.linalg.norm(old.points - v.keypoints, axis=-1)[:, tool][~old.lost[:, tool]]
    assert err_old.max() > 10  # the video does defeat the tracker without the rigid check
    r = track(v)
    err = np.linalg.norm(r.points - v.keypoints, axis=-1)[:, tool]
    assert err[~r.lost[:, tool]].max() <= 2.0, err[~r.lost[:, tool]].max()
    assert r.lost[:, tool][v.occluded[:, tool]].all()  # the hidden head is reported
    assert r.lost[:, tool].sum() <= 8, np.argwhere(r.lost[:, tool])  # and little else is lost
    err_body = np.linalg.norm(r.points - v.keypoints, axis=-1)[:, :4]
    assert not r.lost[:, :4].any() and err_body.max() <= 2.0


def test_hard_video_clip_keeps_the_tool_angle(videos, tmp_path, capsys):
    """End to end on the hard video: the tool points lost in the strike are put back where the rigid
    fit says (not interpolated across a 30 px/frame stroke), so the clip's tool-to-forearm angle
    stays within 3 degrees of the truth; the CLI says which points the check refused."""
    v = videos["hard"]
    out, rep = tmp_path / "hard.json", tmp_path / "rep.json"
    rc = main(["motion", "extract", str(v.path), "--tool-points", fmt_points(v.keypoints[0, 4:]), "--pose", "points",
               "--body-points", fmt_points(v.keypoints[0, :4]), "--out", str(out), "--json", str(rep)])
    printed = capsys.readouterr().out
    assert rc == 0
    r = json.loads(rep.read_text())
    assert r["rigid_predicted"] and r["rigid_failed_frames"] == {}
    assert "refused by the rigid check" in printed
    gt = truth_in_clip(v, r)
    f_gt = amp_features(direct_mapping(gt).apply(gt)[:, FEATURE_ROLE_INDEX])
    f = amp_features(load_clip(out).feature_keypoints())
    assert np.degrees(np.abs(f[:, 10] - f_gt[:, 10])).max() < 3.0  # wrist angle: tool axis vs forearm


def test_rigid_check_rejects_a_point_on_a_look_alike():
    """Check and refusal on their own: one tool point moved onto the next marker is refused, the
    other three verified, and the refused one predicted back within 0.1 px."""
    from hmamp.motion.rigid import check_rigid, fit_similarity

    kp = keypoint_paths(48)
    ref, cur = kp[0, 4:], kp[40, 4:].copy()
    truth = cur[1].copy()
    cur[1] += (cur[2] - cur[1]) / 2  # handle slid halfway to the mid marker
    chk = check_rigid(ref, cur, tol=2.0)
    assert chk.inlier.tolist() == [True, False, True, True]
    assert np.linalg.norm(chk.predicted[1] - truth) < 0.1
    cur[[0, 2]] += [[9, 0], [0, -9]]  # no three agree: the fit fails, and says so
    bad = check_rigid(ref, cur, tol=2.0)
    assert bad.fit is None and not bad.inlier.any() and "no three" in bad.failed
    assert abs(fit_similarity(ref, kp[40, 4:]).scale - 1.0) < 1e-9


def test_tool_tracking_error_within_2px_on_clean_frames(videos):
    v = videos["clean"]
    r = track(v)
    assert not r.lost.any()
    err = np.linalg.norm(r.points - v.keypoints, axis=-1)
    assert err[:, 4:].max() <= 2.0, err[:, 4:].max()
    assert err[:, :4].max() <= 2.0
    # the tool really moves: tracking a still point would not pass
    assert np.linalg.norm(v.keypoints[:, 7] - v.keypoints[0, 7], axis=-1).max() > 50


def test_occluded_frames_are_reported_lost_and_recovered(videos):
    v = videos["occluded"]
    r = track(v)
    assert v.occluded[list(OCCLUDED), 6:].all() and not v.occluded[:, :6].any()
    assert r.lost[v.occluded].all()  # every hidden point-frame is reported
    extra = np.argwhere(r.lost & ~v.occluded)  # taking a point back may need one more frame
    assert all(t == OCCLUDED[-1] + 1 and i in (6, 7) for t, i in extra), extra
    err = np.linalg.norm(r.points - v.keypoints, axis=-1)[~r.lost]
    assert err.max() <= 2.0  # and found again after the panel goes


def test_fill_gaps_interpolates_short_gaps_and_cuts_the_ends():
    t = np.arange(20.0)
    pts = np.stack([np.stack([t, 2 * t], -1), np.stack([-t, t], -1)], axis=1)  # (20, 2, 2) straight lines
    holey = pts.copy()
    holey[5:8, 0] = np.nan  # 3-frame gap inside
    holey[18:, 1] = np.nan  # trailing gap: the clip ends at frame 18
    filled, rep = fill_gaps(holey, ["a", "b"], max_gap=3)
    assert (rep.start, rep.stop) == (0, 18)
    np.testing.assert_allclose(filled, pts[:18])
    assert rep.interpolated == {"a": [(5, 7)]} and rep.cut == {"b": [(18, 19)]}
    assert lost_runs(np.array([0, 1, 1, 0, 1], bool)) == [(1, 2), (4, 4)]


def test_fill_gaps_refuses_long_gaps_and_early_loss():
    pts = np.zeros((30, 1, 2))
    pts[10:20, 0] = np.nan
    with pytest.raises(UserError, match=r"'tip' lost for more than 5 frames in frames 10-19"):
        fill_gaps(pts, ["tip"], max_gap=5)
    pts = np.zeros((30, 1, 2))
    pts[2:, 0] = np.nan  # lost right after the first frame: nothing was tracked
    with pytest.raises(UserError, match="too few frames tracked"):
        fill_gaps(pts, ["tip"], max_gap=5)


def test_parse_points():
    np.testing.assert_allclose(parse_points(" 1,2; 3.5 ,4;", ["a", "b"], "--p"), [[1, 2], [3.5, 4]])
    for bad in ("1,2", "1,2;3", "1,2;x,4", "1;2;3"):
        with pytest.raises(UserError, match=r"\(--p\)$"):
            parse_points(bad, ["a", "b"], "--p")


def test_direct_mapping_scale_pivot_and_mirroring():
    right = keypoint_paths(48, facing="right")
    left = keypoint_paths(48, facing="left")
    m_right, m_left = direct_mapping(right), direct_mapping(left)
    assert not m_right.mirrored and m_left.mirrored
    a, b = m_right.apply(right), m_left.apply(left)
    np.testing.assert_allclose(a, b, atol=1e-9)  # a person facing left gives the same clip
    upper = np.linalg.norm(a[:, 2] - a[:, 1], axis=-1)
    assert np.median(upper) == pytest.approx(GEN3_UPPER_ARM)
    np.testing.assert_allclose(a[:, 0], [[0.0, 0.0, GEN3_PIVOT_HEIGHT]] * 48, atol=1e-12)
    assert (a[..., 1] == 0).all()
    assert (a[:, 7, 0] > a[:, 1, 0]).mean() > 0.5  # the head is in front (+x) of the shoulder
    wind_up = int(np.argmax(a[:, 7, 2]))
    assert a[wind_up, 7, 2] > a[0, 7, 2] + 0.3  # image y down -> robot z up: the wind-up rises


def test_action_span_drops_still_frames():
    path = np.zeros((40, 2))
    path[10:30, 0] = np.linspace(0, 100, 20)
    path[30:, 0] = 100
    assert action_span(point_speed(path, 60.0), pad=2) == (8, 32)  # moving in frames 10-29


@pytest.mark.parametrize("which", ["clean", "left"])
def test_retargeted_features_match_ground_truth(videos, which):
    v = videos[which]
    res = extract(v.path, v.keypoints[0, 4:], PointsPoseDetector(v.keypoints[0, :4]), progress=False)
    a, b = res.report["crop"]
    assert 0 < a and b < v.num_frames  # the still lead-in and tail are cut
    gt = truth_in_clip(v, res.report, "left" if which == "left" else "right")
    f_gt = amp_features(direct_mapping(gt).apply(gt)[:, FEATURE_ROLE_INDEX])
    f = amp_features(res.clip.feature_keypoints())
    for sl in (slice(0, 3), slice(3, 6), slice(6, 9), slice(11, 14)):  # unit directions
        err = np.degrees(np.arccos(np.clip((f[:, sl] * f_gt[:, sl]).sum(-1), -1, 1)))
        assert err.max() < 3.0, (sl, err.max())
    assert np.degrees(np.abs(f[:, 9:11] - f_gt[:, 9:11])).max() < 3.0  # elbow, wrist angles
    assert res.report["mapping"]["mirrored"] == (which == "left")


def test_extract_cli_end_to_end(videos, tmp_path, capsys):
    v = videos["occluded"]
    out, report, overlay = tmp_path / "clip.json", tmp_path / "report.json", tmp_path / "overlay.mp4"
    rc = main(["motion", "extract", str(v.path), "--tool-points", fmt_points(v.keypoints[0, 4:]),
               "--pose", "points", "--body-points", fmt_points(v.keypoints[0, :4]), "--out", str(out),
               "--overlay", str(overlay), "--name", "SYNTH_1", "--json", str(report)])
    assert rc == 0, capsys.readouterr().err
    clip = load_clip(out)
    assert clip.name == "SYNTH_1" and clip.frame_duration == pytest.approx(1 / 60)
    assert 20 <= clip.num_frames < v.num_frames and clip.image_size == (320, 240)
    rep = json.loads(report.read_text())
    assert set(rep["lost_frames"]) == {"mid", "function"}
    assert rep["lost_frames"]["function"] == "30-32" and rep["lost_frames"]["mid"] in ("30-32", "30-33")
    # grasp and handle stay verified while the head is hidden: the head goes where the rigid fit says
    assert rep["rigid_predicted"] == rep["lost_frames"] and rep["interpolated"] == {}
    assert sum(1 for _ in iter_frames(overlay)) == v.num_frames
    if importlib.util.find_spec("hmamp.motion.clip_commands") is not None:
        assert main(["motion", "inspect", str(out)]) == 0


def run_error(argv, capsys) -> str:
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]  # a progress bar may precede the error
    assert lines[-1].startswith("hmamp: error: ") and sum("error" in ln for ln in lines) == 1, err
    return lines[-1]


def test_cli_errors(videos, tmp_path, capsys):
    v = videos["clean"]
    tool, body = fmt_points(v.keypoints[0, 4:]), fmt_points(v.keypoints[0, :4])
    ok = ["--tool-points", tool, "--body-points", body, "--out", str(tmp_path / "c.json")]
    garbage = tmp_path / "garbage.mp4"
    garbage.write_text("not a video")
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    for bad in (garbage, empty):
        line = run_error(["motion", "extract", str(bad), *ok], capsys)
        assert "cannot read the video" in line or "no frames" in line
    assert "not found" in run_error(["motion", "extract", str(tmp_path / "none.mp4"), *ok], capsys)
    assert "outside the 320x240 frame" in run_error(
        ["motion", "extract", str(v.path), "--tool-points", "10,10;20,20;30,30;400,30", "--body-points", body], capsys)
    assert "expected 4 points" in run_error(
        ["motion", "extract", str(v.path), "--tool-points", "10,10;20,20", "--body-points", body], capsys)
    assert "must be 'x,y'" in run_error(
        ["motion", "extract", str(v.path), "--tool-points", "10,10;20,20;a,b;3,3", "--body-points", body], capsys)
    assert "needs --body-points" in run_error(["motion", "extract", str(v.path), "--tool-points", tool], capsys)
    # body points on the bare wall: no person there
    wall = fmt_points(np.array([[250, 40], [260, 40], [270, 40], [280, 40]]))
    assert "nothing to track at point 'hip'" in run_error(
        ["motion", "extract", str(v.path), "--tool-points", tool, "--body-points", wall], capsys)
    g = videos["long_gap"]
    line = run_error(["motion", "extract", str(g.path), "--tool-points", fmt_points(g.keypoints[0, 4:]),
                      "--body-points", fmt_points(g.keypoints[0, :4]), "--out", str(tmp_path / "g.json")], capsys)
    assert line.startswith("hmamp: error: the tool was lost in frames 14-25 (")
    assert not (tmp_path / "g.json").exists() and not (tmp_path / "c.json").exists()


def test_video_with_no_person(tmp_path, capsys):
    blank = tmp_path / "blank.mp4"
    with video_writer(blank, (320, 240), 30.0) as send:
        for _ in range(10):
            send(np.full((240, 320, 3), 128, np.uint8))
    line = run_error(["motion", "extract", str(blank), "--tool-points", "10,10;20,20;30,30;40,40",
                      "--body-points", "50,50;60,60;70,70;80,80"], capsys)
    assert "nothing to track" in line and "no person" in line


def test_mediapipe_missing_model_file_error(videos, capsys):
    v = videos["clean"]
    line = run_error(["motion", "extract", str(v.path), "--tool-points", fmt_points(v.keypoints[0, 4:]),
                      "--pose", "mediapipe", "--pose-model", "/nonexistent/pose.task"], capsys)
    assert "pose model file not found" in line and "--pose-model=/nonexistent/pose.task" in line
