"""Clip loading, validation (one test per corruption), saving, the synthetic clip and the CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hmamp.cli import main
from hmamp.errors import UserError
from hmamp.motion.clip import ROLES, Clip, default_motion_paths, load_clip, load_clips, role_of_column, save_clip
from hmamp.motion.synthetic import synthetic_clip

from conftest import PUBLISHED_CLIPS as PUBLISHED  # noqa: E402
needs_published = pytest.mark.skipif(not PUBLISHED.is_dir(), reason=f"published clips not found at {PUBLISHED}")


@pytest.fixture
def clip_doc(tmp_path) -> dict:
    """A valid clip document (the built-in synthetic clip), to corrupt."""
    path = tmp_path / "good.json"
    save_clip(synthetic_clip(), path)
    return json.loads(path.read_text())


def write(tmp_path: Path, doc, name: str = "clip.json") -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def test_published_clips_load():
    if not PUBLISHED.is_dir():
        pytest.skip(f"published clips not found at {PUBLISHED}")
    clips = load_clips([PUBLISHED])
    assert [c.name for c in clips] == [f"HAMMERING_{i}" for i in range(1, 6)]
    for c in clips:
        assert c.keypoints.shape == (c.num_frames, 8, 3)
        assert 41 <= c.num_frames <= 43 and c.frame_duration == pytest.approx(0.017)
        assert c.weight == 0.5 and c.image_size == (1080, 1920)
        assert np.all(c.keypoints[..., 1] == 0.0)
        # The hammer head rises about half a metre above where it strikes.
        path = c.head_path_to_strike()
        np.testing.assert_allclose(path[-1], 0.0)
        assert 0.4 < path[:, 2].max() < 0.7


def test_columns_found_by_role():
    assert role_of_column("pos_graps_z") == (ROLES.index("grasp"), 2)
    assert role_of_column("pos_hammerfunction_x") == (ROLES.index("function"), 0)
    assert role_of_column("pos_pan_y") == (ROLES.index("function"), 1)
    assert role_of_column("POS_HammerHandle_X") == (ROLES.index("handle"), 0)
    assert role_of_column("pos_tool_mid_z") == (ROLES.index("mid"), 2)
    assert role_of_column("pos_hammerhead_z") == (ROLES.index("function"), 2)
    assert role_of_column("ang_HipElb_x") is None
    assert role_of_column("pos_knee_x") is None


def test_renamed_and_reordered_columns_load_the_same(tmp_path, clip_doc):
    base = load_clip(write(tmp_path, clip_doc, "base.json"))
    names = [n.replace("hammerhead", "pan").replace("hammer", "tool").replace("grasp_z", "graps_z")
             for n in clip_doc["DataF"]]
    order = np.random.default_rng(0).permutation(len(names))
    doc = dict(clip_doc, DataF=[names[i] for i in order], Frames=[[row[i] for i in order] for row in clip_doc["Frames"]])
    np.testing.assert_array_equal(load_clip(write(tmp_path, doc)).keypoints, base.keypoints)


def _drop_key(d):
    del d["Frames"]


def _short_row(d):
    d["Frames"][3] = d["Frames"][3][:-1]


def _nan(d):
    d["Frames"][5][7] = float("nan")


def _inf(d):
    d["Frames"][0][2] = float("inf")


def _text_value(d):
    d["Frames"][1][0] = "0.3"


def _zero_duration(d):
    d["FrameDuration"] = 0.0


def _negative_duration(d):
    d["FrameDuration"] = -0.017


def _two_frames(d):
    d["Frames"] = d["Frames"][:2]
    d["MotionLength"] = 2 * d["FrameDuration"]


def _wrong_length(d):
    d["MotionLength"] = d["MotionLength"] + 0.1


def _missing_role(d):
    d["DataF"] = [n.replace("elbow", "knee") for n in d["DataF"]]


def _duplicate_role(d):
    d["DataF"] = [n.replace("hammerhead", "hammermid") for n in d["DataF"]]


def _negative_weight(d):
    d["MotionWeight"] = -1.0


CORRUPTIONS = {
    "missing key": (_drop_key, "missing key"),
    "short row": (_short_row, "frame 3 has"),
    "NaN": (_nan, "NaN"),
    "inf": (_inf, "NaN/inf"),
    "text value": (_text_value, "not a number"),
    "zero FrameDuration": (_zero_duration, "FrameDuration must be positive"),
    "negative FrameDuration": (_negative_duration, "FrameDuration must be positive"),
    "two frames": (_two_frames, "at least 3 frames"),
    "MotionLength": (_wrong_length, "MotionLength"),
    "missing role": (_missing_role, "no column for the elbow"),
    "duplicate role": (_duplicate_role, "both give the mid"),
    "negative weight": (_negative_weight, "MotionWeight"),
}


@pytest.mark.parametrize("name", list(CORRUPTIONS))
def test_each_corruption_is_refused_with_file_and_reason(tmp_path, clip_doc, name):
    corrupt, reason = CORRUPTIONS[name]
    corrupt(clip_doc)
    path = write(tmp_path, json.dumps(clip_doc))  # json writes NaN/Infinity literals, which JSON readers accept
    with pytest.raises(UserError) as e:
        load_clip(path)
    assert reason in e.value.what
    assert e.value.where == str(path)


@pytest.mark.parametrize("text", ["{not json", "[1, 2, 3]", ""])
def test_invalid_json_is_refused(tmp_path, text):
    path = write(tmp_path, text)
    with pytest.raises(UserError) as e:
        load_clip(path)
    assert e.value.where == str(path)


def test_missing_file_and_empty_folder(tmp_path):
    with pytest.raises(UserError, match="not found"):
        load_clips([tmp_path / "nope.json"])
    with pytest.raises(UserError, match="no \\*.json"):
        load_clips([tmp_path])


def test_save_load_roundtrip(tmp_path):
    rng = np.random.default_rng(3)
    clip = Clip(name="RT", frame_duration=0.02, keypoints=rng.normal(size=(7, 8, 3)), weight=0.25,
                image_size=(640, 480), base="world based")
    path = tmp_path / "sub" / "rt.json"
    save_clip(clip, path)
    back = load_clip(path)
    assert (back.name, back.frame_duration, back.weight, back.image_size, back.base) == ("RT", 0.02, 0.25, (640, 480), "world based")
    np.testing.assert_array_equal(back.keypoints, clip.keypoints)
    doc = json.loads(path.read_text())
    assert doc["MotionLength"] == pytest.approx(7 * 0.02) and len(doc["DataF"]) == 33
    assert all(len(r) == 33 for r in doc["Frames"])
    assert not list(path.parent.glob(".*.tmp"))  # atomic write left no temporary behind


@needs_published
def test_saving_a_published_clip_reproduces_its_angle_columns(tmp_path):
    src = PUBLISHED / "HAMMERING_3_IMG2ARM.json"
    save_clip(load_clip(src), tmp_path / "copy.json")
    a, b = json.loads(src.read_text()), json.loads((tmp_path / "copy.json").read_text())
    np.testing.assert_allclose(np.array(b["Frames"]), np.array(a["Frames"]), atol=1e-9)
    assert b["MotionLength"] == pytest.approx(a["MotionLength"])


def test_shipped_synthetic_clip_is_what_the_generator_makes():
    (path,) = default_motion_paths()
    shipped = load_clip(path)
    fresh = synthetic_clip()
    assert shipped.name == "SYNTHETIC_HAMMERING_1" and "SYNTHETIC" in shipped.name and shipped.weight == 1.0
    np.testing.assert_allclose(shipped.keypoints, fresh.keypoints, atol=1e-12)
    assert shipped.frame_duration == pytest.approx(0.017) and 0.6 < shipped.duration < 0.8
    assert np.all(shipped.keypoints[..., 1] == 0.0)


def test_synthetic_clip_is_a_hammer_blow():
    clip = synthetic_clip()
    kp = clip.keypoints
    head_z = kp[:, ROLES.index("function"), 2]
    # Starts and ends on the strike point; the head rises ~0.5 m in between; the strike ends moving.
    np.testing.assert_allclose(kp[0, -1], kp[-1, -1], atol=1e-9)
    assert clip.strike_frame() == clip.num_frames - 1
    assert 0.4 < head_z.max() - head_z[-1] < 0.6
    speed = np.linalg.norm(np.diff(kp[:, -1], axis=0), axis=1) / clip.frame_duration
    assert speed[-1] > 1.5  # m/s at impact
    top = int(np.argmax(head_z))
    assert clip.num_frames - 1 - top < top  # the strike is faster than the wind-up
    # Rigid segments: constant lengths.
    for a, b in [(0, 2), (2, 3), (3, 7), (5, 6)]:
        lengths = np.linalg.norm(kp[:, a] - kp[:, b], axis=1)
        np.testing.assert_allclose(lengths, lengths[0], atol=1e-12)


@needs_published
def test_synthetic_clip_resembles_the_published_ones():
    human = load_clips([PUBLISHED])
    synth = synthetic_clip()

    def seg(c, a, b):
        return np.linalg.norm(c.keypoints[:, a] - c.keypoints[:, b], axis=1).mean()

    for a, b in [(0, 2), (2, 3), (4, 7), (5, 6)]:
        ref = np.mean([seg(c, a, b) for c in human])
        assert seg(synth, a, b) == pytest.approx(ref, rel=0.05)
    rise = [c.head_path_to_strike()[:, 2].max() for c in human]
    assert min(rise) - 0.05 < synth.head_path_to_strike()[:, 2].max() < max(rise) + 0.05


def test_cli_inspect_prints_and_writes_json(tmp_path, capsys):
    out = tmp_path / "inspect.json"
    paths = [str(p) for p in default_motion_paths()]
    if PUBLISHED.is_dir():
        paths.append(str(PUBLISHED))
    assert main(["motion", "inspect", *paths, "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "SYNTHETIC_HAMMERING_1" in text and "frames 42" in text and "function" in text
    summary = json.loads(out.read_text())["clips"]
    assert len(summary) == (6 if PUBLISHED.is_dir() else 1)  # a folder counts as its 5 clips
    s = summary[0]
    assert s["frames"] == 42 and s["fps"] == pytest.approx(1 / 0.017) and s["weight"] == 1.0
    assert set(s["ranges_m"]) == set(ROLES)


def test_cli_inspect_bad_clip_exits_2_with_one_line(tmp_path, capsys, clip_doc):
    clip_doc["FrameDuration"] = 0
    bad = write(tmp_path, clip_doc, "bad.json")
    good = default_motion_paths()[0]
    assert main(["motion", "inspect", str(good), str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hmamp: error: ") and str(bad) in err[0]
    assert main(["motion", "inspect", str(tmp_path / "missing.json")]) == 2


def test_cli_synth_writes_a_loadable_clip(tmp_path):
    out = tmp_path / "s.json"
    assert main(["motion", "synth", "--out", str(out)]) == 0
    clip = load_clip(out)
    assert clip.name == "SYNTHETIC_HAMMERING_1" and math.isclose(clip.duration, 42 * 0.017)


def test_from_upswing_height_starts_where_the_head_first_reaches_it():
    clip = synthetic_clip()
    z = clip.keypoints[:, 7, 2] - clip.keypoints[clip.strike_frame(), 7, 2]
    top = int(np.argmax(z))
    assert clip.from_upswing_height(0.0) is clip
    for h in (0.1, 0.3):
        cut = clip.from_upswing_height(h)
        start = clip.num_frames - cut.num_frames
        assert np.array_equal(cut.keypoints, clip.keypoints[start:])  # the same clip from frame `start`
        assert z[start] >= h and (z[:start] < h).all() and start <= top
        assert cut.strike_frame() == clip.strike_frame() - start  # same strike, same "nail"
    assert clip.num_frames - clip.from_upswing_height(10.0).num_frames == top  # never that high: the top


@needs_published
def test_reference_clips_cut_the_published_clips_at_the_arm_start_height():
    from hmamp.motion.clip import reference_clips

    for full, cut in zip(load_clips([PUBLISHED]), reference_clips([PUBLISHED], 0.275)):
        rise = cut.keypoints[:, 7, 2] - cut.keypoints[cut.strike_frame(), 7, 2]
        assert rise[0] >= 0.275 and cut.num_frames < full.num_frames
        assert cut.strike_frame() == cut.num_frames - 1  # these clips end on the strike
