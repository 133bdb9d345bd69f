"""``hmamp motion pick`` in a real headless Chromium (Debian's, driven by Playwright), clicking at
known pixels of a rendered video, and the command it prints run for real."""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys

import cv2
import numpy as np
import pytest

from hmamp.cli import main
from hmamp.motion.clip import load_clip
from hmamp.motion.synthetic_video import render_video

CHROMIUM = "/usr/bin/chromium"
pytestmark = pytest.mark.skipif(not os.path.exists(CHROMIUM), reason="no Debian chromium: run 'make browser'")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def start_pick(*args: str) -> tuple[subprocess.Popen, str]:
    # a shell's background job inherits SIGINT ignored, and Python then keeps it ignored: undo that,
    # as a terminal's Ctrl-C would find it
    proc = subprocess.Popen([sys.executable, "-m", "hmamp", "motion", "pick", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    line = proc.stdout.readline()
    assert "http://127.0.0.1:" in line, (line, proc.stderr.read() if proc.poll() is not None else "")
    return proc, re.search(r"http://\S+", line).group(0)


def test_pick_in_chromium_then_extract(tmp_path, capsys):
    from playwright.sync_api import sync_playwright

    v = render_video(tmp_path / "swing.mp4")
    clicks = np.round(v.keypoints[0]).astype(int)  # hip, shoulder, elbow, wrist, grasp, handle, mid, function
    save = tmp_path / "cmd.sh"
    proc, url = start_pick(str(v.path), "--save", str(save))
    assert url.startswith("http://127.0.0.1:")
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 900, "height": 900})
            page.goto(url)
            page.wait_for_function("document.querySelectorAll('#names li').length === 8")
            assert "hip" in page.inner_text("#status")
            box = page.locator("#frame").bounding_box()
            assert (box["width"], box["height"]) == (320, 240)  # shown 1:1: a CSS px is an image px

            def click(x: float, y: float) -> None:
                page.mouse.click(box["x"] + x + 0.5, box["y"] + y + 0.5)  # the centre of pixel (x, y)

            click(5, 5)  # a wrong first click, taken back
            page.click("#undo")
            for i, (x, y) in enumerate(clicks):
                assert page.locator("#done").is_disabled()
                click(x, y)
                if i == 3:
                    assert "grasp" in page.inner_text("#status")
            page.click("#preview")
            page.wait_for_selector("#previews img.preview", timeout=30000)
            assert page.locator("#previews img.preview").count() >= 3
            page.click("#done")
            page.wait_for_selector("body[data-done='1']")
            shown = page.inner_text("#command")
            page.screenshot(path=str(tmp_path / "pick.png"))
            browser.close()
        out, _ = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    command = save.read_text().strip()
    assert command == shown and command in out
    argv = shlex.split(command)
    tool = argv[argv.index("--tool-points") + 1]
    body = argv[argv.index("--body-points") + 1]
    # Chromium reports whole CSS pixels: pixel x is image coordinate x (OpenCV's pixel centres)
    expect = lambda pts: ";".join(f"{x:g},{y:g}" for x, y in pts)  # noqa: E731
    assert tool == expect(clicks[4:]) and body == expect(clicks[:4])
    # the command works as it is
    clip = tmp_path / "clip.json"
    assert argv[:3] == ["hmamp", "motion", "extract"]
    assert main([*argv[1:], "--out", str(clip)]) == 0, capsys.readouterr().err
    assert load_clip(clip).num_frames > 10


def test_pick_on_a_portrait_phone_video_shown_scaled(tmp_path):
    """A 1080x1920 video is shown shrunk to the window: clicks come back in the video's pixels."""
    from playwright.sync_api import sync_playwright

    from hmamp.motion.video import video_writer

    rng = np.random.default_rng(0)
    still = cv2.resize(rng.integers(0, 256, (120, 68, 3), dtype=np.uint8), (1080, 1920), interpolation=cv2.INTER_NEAREST)
    video = tmp_path / "phone.mp4"
    with video_writer(video, (1080, 1920), 30.0) as send:
        for _ in range(3):
            send(still)
    save = tmp_path / "cmd.sh"
    proc, url = start_pick(str(video), "--pose", "mediapipe", "--save", str(save))
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 800, "height": 600})
            page.goto(url)
            page.wait_for_function("document.querySelectorAll('#names li').length === 4")
            box = page.locator("#frame").bounding_box()
            scale = 1920 / box["height"]
            assert scale > 3 and abs(box["width"] * scale - 1080) < 2  # shown at 85% of the window height
            css = [(20, 30), (60, 90), (100, 200), (140, 400)]
            for x, y in css:
                page.mouse.click(box["x"] + x, box["y"] + y)
            page.click("#done")
            page.wait_for_selector("body[data-done='1']")
            browser.close()
        proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    argv = shlex.split(save.read_text())
    got = np.array([[float(v) for v in p.split(",")] for p in argv[argv.index("--tool-points") + 1].split(";")])
    np.testing.assert_allclose(got, np.array(css) * scale, atol=scale)  # within one CSS pixel
    assert argv[argv.index("--pose") + 1] == "mediapipe" and "--body-points" not in argv


def test_pick_listens_on_loopback_only_and_stops_on_ctrl_c(tmp_path):
    v = render_video(tmp_path / "short.mp4", num_frames=6)
    proc, url = start_pick(str(v.path), "--pose", "mediapipe", "--save", str(tmp_path / "c.sh"))
    try:
        port = int(url.rsplit(":", 1)[1].strip("/"))
        with open("/proc/net/tcp") as f:  # the listening socket (state 0A), address in hex
            rows = [ln.split() for ln in f.readlines()[1:]]
        listening = [r[1] for r in rows if r[3] == "0A" and int(r[1].split(":")[1], 16) == port]
        assert listening == ["0100007F:%04X" % port]  # 127.0.0.1 only
        import urllib.request

        info = urllib.request.urlopen(url + "api/info", timeout=5).read().decode()
        assert '"names": ["grasp", "handle", "mid", "function"]' in info
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "interrupted" in err
    assert not (tmp_path / "c.sh").exists()


def test_pick_bad_video_is_one_line(tmp_path, capsys):
    assert main(["motion", "pick", str(tmp_path / "none.mp4")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"hmamp: error: video file not found ({tmp_path / 'none.mp4'})"]
