"""``hmamp motion pick VIDEO``: click the points on the first frame instead of typing pixels.

A small page served from this process, on the loopback address only (127.0.0.1, a free port),
shows the video's first frame; the user clicks the points in the order the page names them (an
undo takes the last one back), previews the tracking on a few later frames, then presses done:
the exact ``hmamp motion extract ...`` command is printed and saved, and the server exits. Ctrl-C
also ends it. Standard library only (http.server): the page is one static file, no framework.
"""

from __future__ import annotations

import base64
import json
import shlex
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from hmamp.errors import UserError
from hmamp.fileio import atomic_path
from hmamp.motion.markers import MarkerTool
from hmamp.motion.tracking import PointTracker
from hmamp.motion.video import MARKED_BODY_ROLES, TOOL_ROLES, VideoInfo, draw_overlay, iter_frames, open_video

PAGE = Path(__file__).with_name("pick") / "index.html"
PREVIEW_FRAMES = 4  # later frames shown with the tracked points drawn
HOST = "127.0.0.1"


def point_names(pose: str) -> tuple[str, ...]:
    """The points to click, in order: the body's (``--pose points``) then the tool's."""
    return (*MARKED_BODY_ROLES, *TOOL_ROLES) if pose == "points" else TOOL_ROLES


def fmt_points(points: np.ndarray) -> str:
    """``(N, 2)`` px -> ``"x,y;x,y;..."``, to 0.1 px."""
    return ";".join(f"{round(float(x), 1):g},{round(float(y), 1):g}" for x, y in points)


def extract_command(video: str, pose: str, points: np.ndarray, tool_markers: str | None = None) -> str:
    """The ``hmamp motion extract`` command line for ``points`` (clicked in :func:`point_names` order)."""
    n_body = len(MARKED_BODY_ROLES) if pose == "points" else 0
    parts = ["hmamp", "motion", "extract", video, "--tool-points", fmt_points(points[n_body:]), "--pose", pose]
    if pose == "points":
        parts += ["--body-points", fmt_points(points[:n_body])]
    if tool_markers:
        parts += ["--tool-markers", tool_markers]
    return shlex.join(parts)


def preview(info: VideoInfo, pose: str, points: np.ndarray, count: int = PREVIEW_FRAMES,
            tool_markers: str | None = None) -> list[dict]:
    """Track ``points`` as ``extract`` would and draw them on ``count`` later frames (PNG, base64)."""
    n_body = len(MARKED_BODY_ROLES) if pose == "points" else 0
    names = point_names(pose)
    frames = iter_frames(info.path)
    first = next(frames)
    if tool_markers:  # the tool from the markers, the body points (if any) tracked
        marks = MarkerTool(first, tool_markers, where="--tool-markers")
        body = PointTracker(first, points[:n_body], names[:n_body], where="clicked points") if n_body else None

        def step(frame: np.ndarray) -> np.ndarray:
            fit = marks.update(frame).fit
            tool = fit.apply(points[n_body:]) if fit is not None else np.full((len(TOOL_ROLES), 2), np.nan)
            return np.concatenate([body.update(frame)[0], tool]) if body else tool
    else:
        groups = [list(range(n_body, n_body + len(TOOL_ROLES)))]
        tracker = PointTracker(first, points, names, groups=groups, where="clicked points")

        def step(frame: np.ndarray) -> np.ndarray:
            return tracker.update(frame)[0]
    last = max(info.frame_count - 1, 1)
    show = sorted({int(round(last * (k + 1) / count)) for k in range(count)})
    out = []
    for t, frame in enumerate(frames, start=1):
        pts = step(frame)
        if t in show:
            kp = np.full((8, 2), np.nan)
            kp[4 - n_body:] = pts  # body points (if any) then the tool, in clip.ROLES order
            lost = ~np.isfinite(kp).all(axis=1)
            ok, png = cv2.imencode(".png", draw_overlay(frame, kp, lost, f"frame {t}"))  # lost: not drawn
            lost_names = [n for n, p in zip(names, pts) if not np.isfinite(p).all()]
            out.append({"frame": t, "png": base64.b64encode(png.tobytes()).decode(), "lost": lost_names})
        if t >= show[-1]:
            break
    frames.close()
    return out


class PickServer(ThreadingHTTPServer):
    """Serves the pick page for one video; ``done`` is set with the command once the page says done."""

    daemon_threads = True

    def __init__(self, video: str, pose: str, save: Path, port: int = 0, tool_markers: str | None = None) -> None:
        self.info = open_video(video)
        self.video_arg = video
        self.pose = pose
        self.save = save
        self.tool_markers = tool_markers
        self.names = point_names(pose)
        first = next(iter_frames(self.info.path))
        if tool_markers:  # show the markers found (an error here if none is)
            marks = MarkerTool(first, tool_markers, where="--tool-markers")
            ids = sorted(marks.ref)
            first = cv2.aruco.drawDetectedMarkers(first.copy(), [marks.ref[i][None].astype(np.float32) for i in ids],
                                                  np.array(ids, np.int32).reshape(-1, 1), (0, 200, 255))
        ok, png = cv2.imencode(".png", first)
        self.first_png = png.tobytes()
        self.command: str | None = None
        super().__init__((HOST, port), Handler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"

    def parse(self, body: dict) -> np.ndarray:
        pts = np.asarray(body.get("points"), dtype=np.float64)
        w, h = self.info.size
        if pts.shape != (len(self.names), 2) or not np.isfinite(pts).all():
            raise UserError(f"expected {len(self.names)} points ({', '.join(self.names)})", "page")
        if (pts < 0).any() or (pts[:, 0] > w - 1).any() or (pts[:, 1] > h - 1).any():
            raise UserError(f"a point is outside the {w}x{h} frame", "page")
        return pts

    def finish(self, pts: np.ndarray) -> str:
        self.command = extract_command(self.video_arg, self.pose, pts, self.tool_markers)
        with atomic_path(self.save) as tmp:
            tmp.write_text(self.command + "\n")
        threading.Thread(target=self.shutdown, daemon=True).start()
        return self.command


class Handler(BaseHTTPRequestHandler):
    server: PickServer

    def log_message(self, format: str, *args) -> None:  # quiet: the terminal shows the command only
        pass

    def _send(self, code: int, body: bytes, kind: str) -> None:
        self.send_response(code)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, obj: dict, code: int = 200) -> None:
        self._send(code, json.dumps(obj).encode(), "application/json")

    def do_GET(self) -> None:
        s = self.server
        if self.path in ("/", "/index.html"):
            self._send(200, PAGE.read_bytes(), "text/html; charset=utf-8")
        elif self.path == "/frame0.png":
            self._send(200, s.first_png, "image/png")
        elif self.path == "/api/info":
            w, h = s.info.size
            self._json({"video": s.video_arg, "width": w, "height": h, "frames": s.info.frame_count,
                        "fps": s.info.fps, "pose": s.pose, "names": list(s.names)})
        else:
            self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")

    def do_POST(self) -> None:
        s = self.server
        try:
            body = json.loads(self.rfile.read(int(self.headers.get("Content-Length", 0))) or b"{}")
            pts = s.parse(body)
            if self.path == "/api/preview":
                self._json({"frames": preview(s.info, s.pose, pts, tool_markers=s.tool_markers)})
            elif self.path == "/api/done":
                self._json({"command": s.finish(pts), "saved": str(s.save)})
            else:
                self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")
        except UserError as e:  # a bad click (flat spot, outside): the page shows it, the server goes on
            self._json({"error": e.line()}, 400)
        except (ValueError, TypeError) as e:
            self._json({"error": f"bad request: {e}"}, 400)


def serve(video: str, pose: str, save: Path, port: int = 0, on_ready: Callable[[str], None] = print,
          tool_markers: str | None = None) -> str:
    """Serve until the page says done (returns the command) or Ctrl-C (KeyboardInterrupt)."""
    server = PickServer(video, pose, save, port, tool_markers)
    try:
        on_ready(server.url)
        server.serve_forever(poll_interval=0.1)
    finally:
        server.server_close()
    assert server.command is not None
    return server.command
