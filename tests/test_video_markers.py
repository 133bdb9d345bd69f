"""Real-footage test bed: a marked hammer swung at human speed, filmed in slow motion and at 30 fps
(motion blur, noise, a lighting change, a hand over a marker), extracted end to end by the CLI.

An extraction writes a clip that covers the whole swing, or writes nothing and names the lost frames.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hmamp.cli import main
from hmamp.motion.clip import load_clip, save_clip
from hmamp.motion.gaps import frames_text, lost_runs
from hmamp.motion.marked_video import SWING_S, Filming, render_marked_video
from hmamp.motion.markers import MarkerTool
from hmamp.motion.pick import fmt_points
from hmamp.motion.swing import find_swing
from hmamp.motion.synthetic_video import Style, keypoint_paths, render_video
from hmamp.motion.video import PointsPoseDetector, extract, iter_frames


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    d = tmp_path_factory.mktemp("marked")
    return {
        # a phone's slow motion: 240 fps captured, 30 fps written in the file
        "240": render_marked_video(d / "slowmo.mp4", Filming(fps=240, shutter_s=1 / 480, container_fps=30)),
        "30": render_marked_video(d / "30fps.mp4", Filming(fps=30, shutter_s=1 / 60)),
        # 30 fps in daylight (1/500 s): sharp; both markers covered for 2 frames after the strike
        "30 sharp": render_marked_video(d / "30sharp.mp4", Filming(fps=30, shutter_s=1 / 500, hide=((0, 1), 0.9, 2))),
    }


def extract_args(v, out, *extra) -> list[str]:
    return ["motion", "extract", str(v.path), "--tool-points", fmt_points(v.keypoints[0, 4:]), "--body-points",
            fmt_points(v.keypoints[0, :4]), "--tool-markers", "DICT_4X4_50", "--out", str(out), *extra]


def one_error_line(capsys) -> str:
    err = [ln for ln in capsys.readouterr().err.replace("\r", "\n").splitlines() if ln.strip()]
    assert err[-1].startswith("hmamp: error: ") and sum("error" in ln for ln in err) == 1, err
    return err[-1]


def tool_angle(d: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(d[..., 1], d[..., 0]))


def angle_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs((a - b + 180) % 360 - 180)


def test_slow_motion_marked_tool_is_within_2px_and_the_clip_is_real_time(videos, tmp_path, capsys):
    v = videos["240"]
    assert v.hidden[:, 0].sum() == 3 and 6 < v.max_head_speed() < 9  # ~6 m/s head: 7 px a frame at 240 fps
    res = extract(v.path, v.keypoints[0, 4:], PointsPoseDetector(v.keypoints[0, :4]), fps=240,
                  tool_markers="DICT_4X4_50", progress=False)
    err = np.linalg.norm(res.keypoints_px[:, 4:] - v.keypoints[:, 4:], axis=-1).max(axis=1)
    assert (err <= 2.0).mean() >= 0.99, np.sort(err)[-5:]
    got, true = (res.keypoints_px[:, [6, 4]] @ [1, -1]), (v.keypoints[:, [6, 4]] @ [1, -1])  # grasp -> mid
    assert angle_diff(tool_angle(got), tool_angle(true)).max() <= 1.0
    assert set(res.report["frame_status"]) == {"detected"}  # the head's marker alone carries the hidden frames
    # the swing found is the true one (same rule on the true head path), and the clip lasts as long in real time
    truth = find_swing(v.keypoints[:, 7], np.zeros(v.num_frames, bool), 240, 80.0, 5)
    s = res.report["swing"]
    assert abs(s["start"] - truth.start) <= 2 and abs(s["strike"] - truth.strike) <= 2
    c0, c1 = res.report["crop"]
    assert res.clip.duration == pytest.approx((c1 - c0) / 240, abs=1 / 60)
    assert res.clip.frame_duration == pytest.approx(1 / 60)
    assert 0.6 * SWING_S < res.clip.duration < 0.9 * SWING_S

    # the CLI without --fps: the file's 30 fps makes the swing 8x slower, and inspect's peak head
    # speed shows which one is right
    out, slow = tmp_path / "clip.json", tmp_path / "slow.json"
    save_clip(res.clip, out)
    assert main(extract_args(v, slow)) == 0
    capsys.readouterr()
    assert 7 < load_clip(slow).duration / res.clip.duration < 8.5
    assert main(["motion", "inspect", str(out), str(slow), "--json", str(tmp_path / "i.json")]) == 0
    printed = capsys.readouterr().out
    speeds = [c["peak_head_speed_m_s"] for c in json.loads((tmp_path / "i.json").read_text())["clips"]]
    assert 4 < speeds[0] < 12 and speeds[1] == pytest.approx(speeds[0] / 8, rel=0.1)
    assert printed.count("was the frame rate right?") == 1


def test_30fps_marked_tool_is_within_5px_or_reported_lost_and_the_extraction_refuses(videos, tmp_path, capsys):
    """A 1/60 s shutter smears the markers over half their side in the wind-up and the strike: those
    frames are lost (never a wrong pose), and the extraction refuses, naming them, writing nothing."""
    v = videos["30"]
    frames = list(iter_frames(v.path))
    tool = MarkerTool(frames[0])
    fits = [tool.frames[0].fit] + [tool.update(f).fit for f in frames[1:]]
    lost = np.array([f is None for f in fits])
    for t, f in enumerate(fits):
        if f is not None:
            assert np.linalg.norm(f.apply(v.keypoints[0, 4:]) - v.keypoints[t, 4:], axis=1).max() <= 5.0, t
    long_runs = [r for r in lost_runs(lost) if r[1] - r[0] + 1 > 5]
    assert long_runs  # this footage cannot be used
    out, rep = tmp_path / "c.json", tmp_path / "r.json"
    for extra in ((), ("--no-crop",)):
        assert main(extract_args(v, out, "--json", str(rep), *extra)) == 2
        line = one_error_line(capsys)
        assert line.startswith(f"hmamp: error: the tool was lost in frames {frames_text(lost_runs(lost))} (")
        assert not out.exists() and not rep.exists()


def test_30fps_sharp_marked_tool_clip_is_within_3_degrees(videos, tmp_path):
    """The same swing at 30 fps with a 1/500 s shutter: every frame is detected but the two with both
    markers covered (filled by the rigid model), and the clip's tool angles are within 3 degrees."""
    v = videos["30 sharp"]
    out, rep = tmp_path / "c.json", tmp_path / "r.json"
    assert main(extract_args(v, out, "--json", str(rep))) == 0
    r = json.loads(rep.read_text())
    covered = v.hidden.all(axis=1)
    assert covered.sum() == 2
    assert r["tool_frames"] == {"detected": frames_text(lost_runs(~covered)), "filled": frames_text(lost_runs(covered))}
    assert len(r["frame_status"]) == v.num_frames
    clip = load_clip(out)
    times = r["crop"][0] / 30 + np.arange(clip.num_frames) * clip.frame_duration
    truth = keypoint_paths(2, v.filming.size, times=times / SWING_S)
    axis = clip.keypoints[:, 6] - clip.keypoints[:, 4]
    got = np.degrees(np.arctan2(axis[:, 2], axis[:, 0]))  # robot x forward, z up
    d = truth[:, 6] - truth[:, 4]
    want = np.degrees(np.arctan2(-d[:, 1], d[:, 0]))  # image y down
    assert angle_diff(got, want).max() < 3.0
    assert clip.duration == pytest.approx((r["crop"][1] - r["crop"][0]) / 30, abs=1 / 30)


def test_markerless_tracker_that_loses_the_swing_refuses(tmp_path, capsys):
    """Identical checkers on the tool, 30 fps, the head at 39 px a frame: the point tracker loses the
    tool in the wind-up for good. Before, extract wrote the first 8 frames (0.27 s) with exit 0."""
    v = render_video(tmp_path / "fast.mp4", num_frames=30, fps=30.0,
                     style=Style(markers="checker", blur=6, exposure=0.5))
    out, rep = tmp_path / "c.json", tmp_path / "r.json"
    for extra in ((), ("--no-crop",)):
        rc = main(["motion", "extract", str(v.path), "--tool-points", fmt_points(v.keypoints[0, 4:]), "--body-points",
                   fmt_points(v.keypoints[0, :4]), "--out", str(out), "--json", str(rep), *extra])
        assert rc == 2
        line = one_error_line(capsys)
        assert line.startswith("hmamp: error: the tool was lost in frames ") and "29 (" in line, line
        assert not out.exists() and not rep.exists()


def test_true_rate_from_the_slow_motion_tag_or_fps(tmp_path):
    """A phone's slow motion says 30 fps in the container and the rate filmed at in its metadata."""
    from hmamp.motion.video import open_video, video_writer

    tagged, plain = tmp_path / "tagged.mp4", tmp_path / "plain.mp4"
    for path, tags in ((tagged, {"com.android.capture.fps": "240.000000"}), (plain, None)):
        with video_writer(path, (64, 48), 30.0, tags) as send:
            for _ in range(3):
                send(np.zeros((48, 64, 3), np.uint8))
    info = open_video(tagged)
    assert (info.fps, info.fps_source) == (240.0, "com.android.capture.fps")
    assert (open_video(plain).fps, open_video(plain).fps_source) == (30.0, "container")
    assert (open_video(tagged, fps=120).fps, open_video(tagged, fps=120).fps_source) == (120, "--fps")


def test_marker_options_and_their_errors(videos, tmp_path, capsys):
    v = videos["30 sharp"]
    out, rep = tmp_path / "c.json", tmp_path / "r.json"
    assert main(extract_args(v, out, "--marker-ids", "1", "--json", str(rep))) == 0  # the head's marker alone
    assert json.loads(rep.read_text())["marker_ids"] == [1]
    out.unlink()
    bad = {("--marker-ids", "7"): "no DICT_4X4_50 marker found on the first frame",
           ("--marker-ids", "99"): "0-49 for DICT_4X4_50", ("--fps", "0"): "must be 1-2000"}
    for extra, what in bad.items():
        assert main(extract_args(v, out, *extra)) == 2
        assert what in one_error_line(capsys)
    args = extract_args(v, out)
    args[args.index("DICT_4X4_50")] = "DICT_4X4_5"
    assert main(args) == 2 and "unknown marker dictionary 'DICT_4X4_5'" in one_error_line(capsys)
    no_markers = [a for a in extract_args(v, out) if a not in ("--tool-markers", "DICT_4X4_50")]
    assert main([*no_markers, "--marker-ids", "1"]) == 2 and "needs --tool-markers" in one_error_line(capsys)
    assert not out.exists()


def test_find_swing_names_a_loss_during_the_swing_and_crops_one_outside_it():
    from hmamp.errors import UserError

    t = np.arange(60.0)
    x = 100 * np.clip((t - 15) / 30, 0, 1)  # moving from frame 15 to 45 (central differences)
    head = np.stack([x, np.zeros_like(x)], -1)
    lost = np.zeros(60, bool)
    s = find_swing(head, lost, 60.0, 50.0, 5)
    assert (s.start, s.strike, s.seen) == (15, 45, (0, 60)) and s.crop(60.0) == (12, 49)  # 3 still frames a side
    lost[52:] = True  # lost in the still tail: cropped away, said so
    s = find_swing(np.where(lost[:, None], np.nan, head), lost, 60.0, 50.0, 5)
    assert (s.start, s.strike) == (15, 45) and "frames 52-59 (tool lost) are outside the swing" in s.why
    lost[:] = False
    lost[30:] = True  # lost while the head moves: an error naming the frames
    with pytest.raises(UserError) as e:
        find_swing(np.where(lost[:, None], np.nan, head), lost, 60.0, 50.0, 5)
    assert str(e.value).startswith("the tool was lost in frames 30-59 (the head was still moving at frame 29")
