"""The tool's points are one rigid body: check tracked points against each other.

A side-view tool moves in the image by a 2-D similarity (rotation, scale, shift) of its first-frame
shape, up to the camera's projection. :func:`check_rigid` finds the largest set of tracked points
that one similarity explains within a tolerance (every pair proposes a similarity, the one most
points agree with wins, then a least-squares refit on those), marks the others as outliers and
predicts where every member should be. With fewer than three points to compare, the check falls
back to the one thing two points can show (their distance, against the last good scale) or, below
two, fails: a frame whose rigid fit fails is reported, and its points are not vouched for.

:func:`template_search` is the fallback finder for a point the fit rejected: normalised
cross-correlation of its last good patch, turned by the group's rotation since then, over a small
window around the rigid prediction.

Hand-written rather than ``cv2.estimateAffinePartial2D(method=cv2.RANSAC)``: with four points,
trying all six pairs is exact and deterministic, and the two-point and scale checks need the fit's
own numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import cv2
import numpy as np


@dataclass(frozen=True)
class Similarity:
    """``z -> a * z + b`` on points as complex numbers ``x + iy`` (image px)."""

    a: complex
    b: complex

    @property
    def scale(self) -> float:
        return abs(self.a)

    def apply(self, pts: np.ndarray) -> np.ndarray:
        """``(K, 2)`` px -> ``(K, 2)`` px."""
        z = self.a * (pts[:, 0] + 1j * pts[:, 1]) + self.b
        return np.stack([z.real, z.imag], -1)


def fit_similarity(src: np.ndarray, dst: np.ndarray) -> Similarity:
    """Least-squares similarity ``src (K, 2) -> dst (K, 2)``, K >= 2 (K = 1: a pure shift)."""
    zs = src[:, 0] + 1j * src[:, 1]
    zd = dst[:, 0] + 1j * dst[:, 1]
    ms, md = zs.mean(), zd.mean()
    den = float(np.sum(np.abs(zs - ms) ** 2))
    a = complex(np.sum((zd - md) * np.conj(zs - ms)) / den) if len(zs) > 1 and den > 1e-9 else 1.0 + 0j
    return Similarity(a, complex(md - a * ms))


@dataclass
class RigidCheck:
    """What :func:`check_rigid` found for one frame of one rigid group."""

    inlier: np.ndarray  # (K,) bool: tracked and agrees with the fit
    residual: np.ndarray  # (K,) px from the fit's prediction (NaN where not tracked)
    predicted: np.ndarray  # (K, 2) px where the fit puts every member (NaN where the fit failed)
    fit: Similarity | None  # None: the fit failed
    failed: str = ""  # why the fit failed ('' = it did not)


def check_rigid(ref: np.ndarray, cur: np.ndarray, tol: float, last_scale: float | None = None,
                max_scale_step: float = 0.2) -> RigidCheck:
    """Check tracked points ``cur (K, 2)`` (NaN = not tracked) against the rigid shape ``ref (K, 2)``.

    ``tol`` px: the largest distance from the fit's prediction that a point may have.
    ``last_scale``: the fit's scale in the last good frame; a jump by more than ``max_scale_step``
    (fraction) fails the fit, as do fewer than two agreeing points.
    """
    k = len(ref)
    have = np.flatnonzero(np.isfinite(cur).all(axis=1))
    nan = np.full(k, np.nan)

    def failed(why: str) -> RigidCheck:
        return RigidCheck(np.zeros(k, bool), nan.copy(), np.full((k, 2), np.nan), None, why)

    def scale_ok(fit: Similarity) -> bool:
        return last_scale is None or abs(fit.scale / last_scale - 1.0) <= max_scale_step

    if len(have) < 2:
        return failed(f"{len(have)} point tracked, nothing to check it against")
    best: tuple[int, float, np.ndarray] | None = None
    for i, j in combinations(have, 2):
        fit = fit_similarity(ref[[i, j]], cur[[i, j]])
        if not scale_ok(fit):
            continue
        res = np.linalg.norm(fit.apply(ref[have]) - cur[have], axis=1)
        agree = have[res <= tol]
        key = (len(agree), -float(res[res <= tol].sum()))
        if best is None or key > best[:2]:
            best = (key[0], key[1], agree)
    if best is None:
        return failed("the tool's size jumped between frames")
    agree = best[2]
    if len(have) >= 3 and len(agree) < 3:
        return failed("no three tool points agree on one rigid motion")
    if len(have) == 2 and last_scale is None:
        return failed("2 points tracked and no earlier scale to check their distance")
    fit = fit_similarity(ref[agree], cur[agree])
    pred = fit.apply(ref)
    res = nan.copy()
    res[have] = np.linalg.norm(pred[have] - cur[have], axis=1)
    inlier = np.zeros(k, bool)
    inlier[have] = res[have] <= tol
    if inlier.sum() < len(agree):  # the refit pushed a member out: keep the consensus set
        inlier[:] = False
        inlier[agree] = True
    return RigidCheck(inlier, res, pred, fit)


def smear_kernel(v: np.ndarray) -> np.ndarray:
    """Motion-blur kernel: a normalised anti-aliased line along ``v`` (px), centred."""
    n = 2 * int(np.ceil(np.linalg.norm(v) / 2)) + 3
    k = np.zeros((n * 8, n * 8), np.uint8)  # drawn 8x larger, then shrunk: sub-pixel ends
    c = (n * 8 - 1) / 2
    a, b = np.array([c, c]) - 4 * v, np.array([c, c]) + 4 * v
    cv2.line(k, tuple(np.round(a * 16).astype(int)), tuple(np.round(b * 16).astype(int)), 255, 8, cv2.LINE_AA, 4)
    k = cv2.resize(k.astype(np.float32), (n, n), interpolation=cv2.INTER_AREA)
    return k / k.sum()


def template_search(ref_gray: np.ndarray, ref_pt: np.ndarray, gray: np.ndarray, guess: np.ndarray,
                    turn: complex, window: int, radius: int,
                    smears: tuple[np.ndarray, ...] = ()) -> tuple[np.ndarray, float]:
    """Find the patch around ``ref_pt`` in ``ref_gray`` again in ``gray`` near ``guess``.

    The patch (``window`` px square) is first rotated and scaled by ``turn`` (the group's
    similarity from then to now); the search covers ``guess`` +- ``radius`` px. ``smears``: motion
    blurs (px vectors, the smear during the exposure) to try on the patch besides none. Returns the
    best match, sub-pixel (parabola through the peak's neighbours), and its normalised correlation.
    """
    half = window // 2
    side = 2 * window + 1
    big = cv2.getRectSubPix(ref_gray, (side, side), (float(ref_pt[0]), float(ref_pt[1])))
    c = (side - 1) / 2.0
    m = np.array([[turn.real, -turn.imag, 0.0], [turn.imag, turn.real, 0.0]])
    m[:, 2] = [c, c] - m[:, :2] @ [c, c]
    turned = cv2.warpAffine(big, m, (side, side), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    size = 2 * (radius + half) + 1
    area = cv2.getRectSubPix(gray, (size, size), (float(guess[0]), float(guess[1]))).astype(np.float32)
    best, x, y, score = -2.0, 0, 0, None
    for v in (None, *smears):
        patch = turned.astype(np.float32)
        if v is not None and np.linalg.norm(v) >= 1.0:
            patch = cv2.filter2D(patch, -1, smear_kernel(np.asarray(v, float)), borderType=cv2.BORDER_REPLICATE)
        elif v is not None:
            continue
        tmpl = patch[window - half: window + half + 1, window - half: window + half + 1]
        sc = cv2.matchTemplate(area, tmpl, cv2.TM_CCOEFF_NORMED)
        _, b, _, (xb, yb) = cv2.minMaxLoc(sc)
        if b > best:
            best, x, y, score = b, xb, yb, sc

    def vertex(l: float, m0: float, r: float) -> float:
        den = l - 2 * m0 + r
        return 0.0 if abs(den) < 1e-9 else float(np.clip(0.5 * (l - r) / den, -0.5, 0.5))

    dx = vertex(score[y, x - 1], score[y, x], score[y, x + 1]) if 0 < x < score.shape[1] - 1 else 0.0
    dy = vertex(score[y - 1, x], score[y, x], score[y + 1, x]) if 0 < y < score.shape[0] - 1 else 0.0
    found = np.array([guess[0] + (x + dx - radius), guess[1] + (y + dy - radius)])
    return found, float(best)
