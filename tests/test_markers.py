"""Printed tool markers: the sheet at true scale, per-frame detection, the check between markers."""

from __future__ import annotations

import re
import zlib

import cv2
import numpy as np
import pytest

from hmamp.cli import main
from hmamp.motion.marked_video import marker_quads, marker_textures, render_marked_frame
from hmamp.motion.markers import MarkerTool, detect, interpolate_fit, make_detector
from hmamp.motion.rigid import Similarity
from hmamp.motion.synthetic_video import keypoint_paths

SIZE = (480, 360)


def pdf_image_widths_pt(pdf: bytes) -> list[float]:
    """Width (pt) of every image the PDF's pages draw: the ``a b c d e f cm /Im Do`` placements (the
    matrix that scales the image's unit square, after a pure translation)."""
    widths = []
    for m in re.finditer(rb"stream\r?\n(.*?)\r?\nendstream", pdf, re.S):
        try:
            content = zlib.decompress(m.group(1))
        except zlib.error:
            continue  # an image's own data, not a page's drawing
        num = rb"([-\d.]+)\s+"
        for a, b, *_ in re.findall(num * 6 + rb"cm\s*/\w+\s+Do", content):
            widths.append(float(np.hypot(float(a), float(b))))
    return widths


@pytest.mark.parametrize("size_m, dict_name", [(0.03, "DICT_4X4_50"), (0.06, "DICT_APRILTAG_36h11")])
def test_sheet_prints_markers_at_the_size_asked(tmp_path, capsys, size_m, dict_name):
    out = tmp_path / "sheet.pdf"
    assert main(["motion", "markers", "--out", str(out), "--dict", dict_name, "--ids", "0", "1", "2",
                 "--size", str(size_m)]) == 0
    assert "sheet.png" in capsys.readouterr().out
    widths = pdf_image_widths_pt(out.read_bytes())
    metres = [w / 72 * 0.0254 for w in widths]
    markers = [m for m in metres if abs(m / size_m - 1) < 0.1]
    assert len(markers) == 3, widths
    for m in markers:
        assert m == pytest.approx(size_m, rel=0.005)
    bar = [m for m in metres if m not in markers]
    assert len(bar) == 1 and bar[0] == pytest.approx(0.05, rel=0.005)  # the 5 cm check bar
    # the PNG (300 dpi): the markers are found by the detector that extract uses, at the size asked
    png = cv2.imread(str(out.with_suffix(".png")))
    found = detect(make_detector(dict_name), png)
    assert sorted(found) == [0, 1, 2]
    for corners in found.values():
        side_m = np.linalg.norm(np.roll(corners, -1, 0) - corners, axis=1).mean() / 300 * 0.0254
        assert side_m == pytest.approx(size_m, rel=0.005)


def test_sheet_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "sheet.pdf"
    for args, what in ((["--dict", "DICT_5X5_9"], "unknown marker dictionary"),
                       (["--ids", "0", "50"], "0-49"), (["--ids", "1", "1"], "distinct"),
                       (["--size", "0.5"], "0.005-0.15 m")):
        assert main(["motion", "markers", "--out", str(out), *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("hmamp: error: ") and what in err[0], err
    assert list(tmp_path.iterdir()) == []


def frame(kp: np.ndarray, quads: list[np.ndarray] | None = None, covered: tuple[int, ...] = ()) -> np.ndarray:
    big = render_marked_frame(kp, SIZE, marker_textures("DICT_4X4_50", (0, 1)), covered, quads).astype(np.float32)
    return cv2.resize(big, SIZE, interpolation=cv2.INTER_AREA).round().astype(np.uint8)


def test_marker_pose_carries_the_tool_points_and_a_marker_that_moved_is_refused():
    """The tool turned 70 degrees: its points follow the markers within 0.3 px; a marker that
    slipped 8 px along the handle disagrees with the other one and is refused (the last pose
    decides between two); a frame with both markers covered is lost."""
    kp = keypoint_paths(2, SIZE, times=np.array([0.0, 0.62, 0.64]))
    turn = np.degrees(np.arctan2(*(kp[1, 6] - kp[1, 4])[::-1]) - np.arctan2(*(kp[0, 6] - kp[0, 4])[::-1]))
    assert abs(turn) > 60
    tool = MarkerTool(frame(kp[0]))
    assert sorted(tool.ref) == [0, 1]
    r = tool.update(frame(kp[1]))
    assert r.used == (0, 1) and r.refused == ()
    assert np.abs(r.fit.apply(kp[0, 4:]) - kp[1, 4:]).max() < 0.3
    quads = marker_quads(kp[2])
    axis = (kp[2, 6] - kp[2, 4]) / np.linalg.norm(kp[2, 6] - kp[2, 4])
    quads[1] = quads[1] + 8 * axis  # the head's marker slipped
    r = tool.update(frame(kp[2], quads))
    assert r.used == (0,) and r.refused == (1,)
    assert np.abs(r.fit.apply(kp[0, 4:]) - kp[2, 4:]).max() < 1.0
    assert tool.update(frame(kp[2], covered=(0, 1))).fit is None


def test_no_marker_on_the_first_frame_is_one_line():
    from hmamp.errors import UserError

    kp = keypoint_paths(2, SIZE, times=np.array([0.0]))
    with pytest.raises(UserError, match="no DICT_4X4_50 marker found on the first frame"):
        MarkerTool(frame(kp[0], covered=(0, 1)))
    with pytest.raises(UserError, match="no DICT_6X6_250 marker"):  # printed from another dictionary
        MarkerTool(frame(kp[0]), "DICT_6X6_250")


def test_interpolated_pose_turns_and_moves_halfway():
    a = Similarity(1 + 0j, 0j)
    b = Similarity(complex(np.exp(1j * np.radians(40))), 10 + 0j)
    half = interpolate_fit(a, b, 0.5, 5 + 5j)
    assert np.degrees(np.angle(half.a)) == pytest.approx(20)
    assert abs(half.scale - 1) < 1e-12
    c = np.array([[5.0, 5.0]])
    np.testing.assert_allclose(half.apply(c), (a.apply(c) + b.apply(c)) / 2, atol=1e-12)
