"""``hmamp motion pick VIDEO --tool-markers DICT``: the page's own API (what its buttons call), over
HTTP from a real server process; no browser needed (tests/test_pick.py drives the page in Chromium)."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
import urllib.request

import cv2
import numpy as np

from hmamp.cli import main
from hmamp.motion.clip import load_clip
from hmamp.motion.marked_video import Filming, render_marked_video
from hmamp.motion.synthetic_video import render_video

DRAWN = (0, 200, 255)  # BGR of the detected markers' outline on the page's first frame


def post(url: str, body: dict) -> dict:
    req = urllib.request.Request(url, json.dumps(body).encode(), {"Content-Type": "application/json"})
    return json.loads(urllib.request.urlopen(req, timeout=60).read())


def test_pick_shows_the_markers_previews_them_and_prints_the_marker_command(tmp_path, capsys):
    v = render_marked_video(tmp_path / "swing.mp4", Filming(fps=30, shutter_s=1 / 500, hide=None))
    save = tmp_path / "cmd.sh"
    proc = subprocess.Popen([sys.executable, "-m", "hmamp", "motion", "pick", str(v.path), "--tool-markers",
                             "DICT_4X4_50", "--save", str(save)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:\d+/", line).group(0)
        page = cv2.imdecode(np.frombuffer(urllib.request.urlopen(url + "frame0.png", timeout=10).read(), np.uint8),
                            cv2.IMREAD_COLOR)
        drawn = np.argwhere((page == DRAWN).all(axis=-1))[:, ::-1]  # (x, y) of the outline's pixels
        assert len(drawn) > 50
        for quad_corner in (v.keypoints[0, 4] + v.keypoints[0, 6]) / 2, v.keypoints[0, 6]:
            assert np.linalg.norm(drawn - quad_corner, axis=1).min() < 20  # around both markers
        clicks = np.round(v.keypoints[0], 1).tolist()
        frames = post(url + "api/preview", {"points": clicks})["frames"]
        assert len(frames) >= 3 and all(f["lost"] == [] for f in frames)
        command = post(url + "api/done", {"points": clicks})["command"]
        out, _ = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and command in out and save.read_text().strip() == command
    argv = shlex.split(command)
    assert argv[argv.index("--tool-markers") + 1] == "DICT_4X4_50"
    clip = tmp_path / "clip.json"
    assert main([*argv[1:], "--out", str(clip)]) == 0, capsys.readouterr().err
    assert load_clip(clip).num_frames > 20


def test_pick_with_markers_on_an_unmarked_video_is_one_line(tmp_path, capsys):
    v = render_video(tmp_path / "plain.mp4", num_frames=4)
    assert main(["motion", "pick", str(v.path), "--tool-markers", "DICT_4X4_50"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hmamp: error: no DICT_4X4_50 marker found on the first frame")
