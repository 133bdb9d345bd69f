"""Printed fiducial markers on the tool (ArUco / AprilTag): a printable sheet and the tool's pose per frame.

A marked tool is *detected* in every frame on its own (``cv2.aruco.ArucoDetector``, sub-pixel
corners), never tracked from the last frame: it cannot drift, it may turn as fast as it likes, and
a frame without a marker is known to be lost. Seen from the side, a flat marker on the tool moves
in the image by a 2-D similarity of its first-frame corners (rotation, scale, shift); the tool
points clicked once on the first frame ride along as fixed offsets in the markers' frame. With
two or more markers, each one's motion is checked against the others' (their relative pose is
the first frame's) and one that disagrees is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from hmamp.errors import UserError
from hmamp.fileio import atomic_path
from hmamp.motion.rigid import Similarity, fit_similarity

DEFAULT_DICT = "DICT_4X4_50"
A4_IN = (8.27, 11.69)  # sheet size, inches
CHECK_BAR_M = 0.05  # the printed check bar, m
AGREE_TOL_PX = 2.0  # px, a marker's corners farther than this from the others' fit disagree...
AGREE_TOL_FRAC = 0.1  # ...or this fraction of the marker's side, if larger


def dictionary(name: str, where: str = "--tool-markers") -> cv2.aruco.Dictionary:
    """The OpenCV predefined dictionary ``name`` (``DICT_4X4_50``, ``DICT_APRILTAG_36h11``, ...)."""
    names = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))
    if name not in names:
        raise UserError(f"unknown marker dictionary {name!r}; one of {', '.join(names)}", where)
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def check_ids(dict_name: str, ids: Sequence[int], where: str = "--ids") -> list[int]:
    """``ids`` as a list, each one in the dictionary and none twice."""
    n = dictionary(dict_name).bytesList.shape[0]
    out = [int(i) for i in ids]
    bad = [i for i in out if not 0 <= i < n]
    if bad or not out or len(set(out)) != len(out):
        raise UserError(f"marker ids must be distinct, 0-{n - 1} for {dict_name}; got {' '.join(map(str, out))}", where)
    return out


def marker_image(dict_name: str, marker_id: int, side_px: int) -> np.ndarray:
    """The marker (its black border at the image's edge), ``side_px`` square, uint8."""
    return cv2.aruco.generateImageMarker(dictionary(dict_name), int(marker_id), int(side_px), borderBits=1)


def write_sheet(out: str | Path, dict_name: str = DEFAULT_DICT, ids: Sequence[int] = (0, 1, 2, 3),
                side_m: float = 0.03) -> list[Path]:
    """Write a printable A4 sheet of markers at true scale as ``out`` (.pdf) and beside it (.png).

    Each marker is ``side_m`` m across its black border, with its id and side printed beside it,
    and a 5 cm check bar to measure the print with. Returns the files written (atomic writes).
    """
    import matplotlib  # optional: matplotlib, only for the printable sheet

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # optional, as above (after the Agg backend is chosen)

    ids = check_ids(dict_name, ids)
    side_in = side_m / 0.0254
    if not 0.005 <= side_m <= 0.15:
        raise UserError(f"marker side must be 0.005-0.15 m, got {side_m:g}", "--size")
    w_in, h_in = A4_IN
    margin, gap = 0.8, 0.6
    per_row = max(1, int((w_in - 2 * margin + gap) // (side_in + gap)))
    rows = -(-len(ids) // per_row)
    if margin + rows * (side_in + gap + 0.3) + 1.5 > h_in:
        raise UserError(f"{len(ids)} markers of {side_m:g} m do not fit one A4 sheet", "--ids")
    fig = plt.figure(figsize=A4_IN)
    fig.text(margin / w_in, 1 - 0.5 / h_in, f"hmamp tool markers: {dict_name}, side {1000 * side_m:g} mm "
             "(print at 100 %, no 'fit to page'; tape flat on the handle and on the head, facing the camera)",
             fontsize=7, va="top")
    side_px = 6 * 40  # image px; shown unsampled ('none'), so the PDF carries them exactly
    for k, marker_id in enumerate(ids):
        r, c = divmod(k, per_row)
        x = margin + c * (side_in + gap)
        y = h_in - 1.0 - side_in - r * (side_in + gap + 0.3)  # from the bottom, inches
        ax = fig.add_axes((x / w_in, y / h_in, side_in / w_in, side_in / h_in))
        ax.imshow(marker_image(dict_name, marker_id, side_px), cmap="gray", vmin=0, vmax=255,
                  interpolation="none", aspect="auto")
        ax.set_axis_off()
        fig.text(x / w_in, (y - 0.08) / h_in, f"id {marker_id}, {1000 * side_m:g} mm", fontsize=7, va="top")
    bar_y = 0.9
    bar = fig.add_axes((margin / w_in, bar_y / h_in, CHECK_BAR_M / 0.0254 / w_in, 0.08 / h_in))
    bar.imshow(np.zeros((1, 10)), cmap="gray", vmin=0, vmax=1, interpolation="none", aspect="auto")
    bar.set_axis_off()
    fig.text(margin / w_in, (bar_y - 0.06) / h_in, "check bar: 50 mm", fontsize=7, va="top")
    out = Path(out)
    pdf, png = out.with_suffix(".pdf"), out.with_suffix(".png")
    try:
        for path, fmt in ((pdf, "pdf"), (png, "png")):
            with atomic_path(path) as tmp:
                fig.savefig(tmp, format=fmt, dpi=300)
    finally:
        plt.close(fig)
    return [pdf, png]


def make_detector(dict_name: str) -> cv2.aruco.ArucoDetector:
    """An ArUco detector for ``dict_name`` with sub-pixel corner refinement."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    params.cornerRefinementWinSize = 3
    return cv2.aruco.ArucoDetector(dictionary(dict_name), params)


TEMPLATE_CELL = 8  # px per marker cell of the template that refine_corners aligns


def marker_template(dict_name: str, marker_id: int) -> np.ndarray:
    """The marker on a one-cell white margin (as printed), ``TEMPLATE_CELL`` px a cell, float32."""
    c = TEMPLATE_CELL
    img = marker_image(dict_name, marker_id, 6 * c)
    return cv2.copyMakeBorder(img, c, c, c, c, cv2.BORDER_CONSTANT, value=255).astype(np.float32)


def refine_corners(gray: np.ndarray, template: np.ndarray, corners: np.ndarray) -> np.ndarray | None:
    """The marker's corners ``(4, 2)`` px, refined by aligning its whole template to the image.

    The detector's corners come from the edges near each corner (about 0.5 px off in a noisy,
    blurred frame; a 3 px error at a tool point two marker sides away). ``cv2.findTransformECC``
    (an affine warp, started from the detected corners) uses every pixel of the marker: about
    0.1 px. None where the alignment does not converge.
    """
    c = TEMPLATE_CELL
    lo, hi = c - 0.5, 7 * c - 0.5  # the black square's corners in the template, pixel-centre coordinates
    square = np.float32([(lo, lo), (hi, lo), (hi, hi), (lo, hi)])
    warp = cv2.getAffineTransform(square[:3], corners[:3].astype(np.float32))
    try:
        _, warp = cv2.findTransformECC(template, gray, warp.astype(np.float32), cv2.MOTION_AFFINE,
                                       (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4), None, 1)
    except cv2.error:
        return None
    out = cv2.transform(square[None], warp)[0].astype(np.float64)
    if np.abs(out - corners).max() > 0.25 * np.linalg.norm(corners[0] - corners[2]):
        return None  # wandered off: not this marker
    return out


def detect(detector: cv2.aruco.ArucoDetector, frame: np.ndarray,
           templates: dict[int, np.ndarray] | None = None) -> dict[int, np.ndarray]:
    """Markers in ``frame``: id -> corners ``(4, 2)`` px (a marker seen twice in a frame is ignored).

    ``templates``: id -> :func:`marker_template`; those markers' corners are refined by
    :func:`refine_corners` (a marker whose refinement fails is dropped).
    """
    gray = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None:
        return {}
    ids = ids.ravel().tolist()
    out = {i: c.reshape(4, 2).astype(np.float64) for i, c in zip(ids, corners) if ids.count(i) == 1}
    if templates:
        g = gray.astype(np.float32)
        refined = {i: refine_corners(g, templates[i], c) if i in templates else c for i, c in out.items()}
        out = {i: c for i, c in refined.items() if c is not None}
    return out


@dataclass
class MarkerFrame:
    """One frame of the marked tool."""

    fit: Similarity | None  # first frame -> this frame (None: lost)
    used: tuple[int, ...] = ()  # ids that agreed and gave the fit
    refused: tuple[int, ...] = ()  # ids found but disagreeing with the others


@dataclass
class MarkerTool:
    """The tool's pose from the markers seen on the first frame, one frame at a time.

    ``ids``: the marker ids that belong to the tool (None: every one seen on the first frame).
    """

    first_frame: np.ndarray
    dict_name: str = DEFAULT_DICT
    ids: Sequence[int] | None = None
    where: str = "--tool-markers"
    detector: cv2.aruco.ArucoDetector = field(init=False)
    templates: dict[int, np.ndarray] = field(init=False)  # id -> marker_template
    ref: dict[int, np.ndarray] = field(init=False)  # id -> first-frame corners (4, 2) px
    frames: list[MarkerFrame] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        self.detector = make_detector(self.dict_name)
        wanted = None if self.ids is None else set(check_ids(self.dict_name, self.ids, self.where))
        seen = [i for i in detect(self.detector, self.first_frame) if wanted is None or i in wanted]
        self.templates = {i: marker_template(self.dict_name, i) for i in seen}
        seen = detect(self.detector, self.first_frame, self.templates)
        seen = {i: c for i, c in seen.items() if i in self.templates}
        if not seen:
            raise UserError(f"no {self.dict_name} marker found on the first frame: is the tool marked, the "
                            "marker flat and facing the camera, the dictionary the one printed?", self.where)
        self.ref = seen
        self.frames = [MarkerFrame(Similarity(1 + 0j, 0j), tuple(sorted(seen)))]

    def side_px(self) -> float:
        """Mean side of the markers on the first frame, px."""
        return float(np.mean([np.linalg.norm(np.roll(c, -1, 0) - c, axis=1).mean() for c in self.ref.values()]))

    def update(self, frame: np.ndarray) -> MarkerFrame:
        """Detect the markers in the next frame and fit the tool's motion since the first frame."""
        found = {i: c for i, c in detect(self.detector, frame, self.templates).items() if i in self.ref}
        result = self._agree(found)
        self.frames.append(result)
        return result

    def _agree(self, found: dict[int, np.ndarray]) -> MarkerFrame:
        """The largest set of markers whose corners one similarity explains; the rest refused."""
        if not found:
            return MarkerFrame(None)
        ids = sorted(found)
        fits = {i: fit_similarity(self.ref[i], found[i]) for i in ids}
        tol = max(AGREE_TOL_PX, AGREE_TOL_FRAC * self.side_px() * np.mean([f.scale for f in fits.values()]))

        def agreeing(fit: Similarity) -> list[int]:
            return [j for j in ids if np.linalg.norm(fit.apply(self.ref[j]) - found[j], axis=1).max() <= tol]

        sets = {i: agreeing(fits[i]) for i in ids}
        best = max(len(s) for s in sets.values())
        cands = [i for i in ids if len(sets[i]) == best]
        if len(cands) > 1 and best == 1 and len(ids) > 1:
            # markers that disagree and none with a majority: keep the one nearest the last pose
            last = next((f.fit for f in reversed(self.frames) if f.fit is not None), None)
            if last is not None:
                cands.sort(key=lambda i: np.linalg.norm(last.apply(self.ref[i]) - found[i], axis=1).mean())
        used = sets[cands[0]]
        src = np.concatenate([self.ref[i] for i in used])
        dst = np.concatenate([found[i] for i in used])
        return MarkerFrame(fit_similarity(src, dst), tuple(used), tuple(i for i in ids if i not in used))


def interpolate_fit(f0: Similarity, f1: Similarity, u: float, centre: complex) -> Similarity:
    """The similarity a fraction ``u`` of the way from ``f0`` to ``f1``: turn and log-scale
    interpolated, and the point ``centre`` (first-frame px, complex) moved along a straight line."""
    a = f0.a * (f1.a / f0.a) ** u
    c0, c1 = f0.a * centre + f0.b, f1.a * centre + f1.b
    return Similarity(complex(a), complex(c0 + u * (c1 - c0) - a * centre))
