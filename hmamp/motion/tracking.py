"""Point tracking through a video: pyramidal Lucas–Kanade with a forward–backward check.

A point is *tracked* in a frame when LK converges, tracking the found point back lands within
``fb_threshold`` px of where it started, the patch still looks like the last good one (normalised
cross-correlation) and the point is inside the frame. Otherwise it is *lost* in that frame. A lost
point is looked for again in every later frame, starting from its last good frame: points of a
rigid group (the tool) predict where a lost member went from the members still tracked (a 2-D
similarity transform), other points from where they were last seen. Each frame tries a few
starting guesses (last position, constant-acceleration prediction, rigid-group prediction) at a
fine and a coarse pyramid and keeps the accepted result with the smallest forward–backward error.

LK alone can slide along a line or jump to a look-alike marker and still pass every one of those
checks. So each frame the points of a rigid group are then checked against each other
(:func:`hmamp.motion.rigid.check_rigid`): a point the group's similarity fit does not explain
within ``rigid_tol`` is *rejected* (lost), and looked for again near where the fit puts it (LK from
that guess, then a rotated-template search). LK follows the last frame and so drifts, and a drift
of the whole tool is itself rigid: so every group point must also match its *first-frame* patch,
turned as the tool turned (``anchor``); one that does not (heavy motion blur, a look-alike) is
lost, one found elsewhere is moved there. When LK loses the group, its members are looked for
where the group's motion so far says it went. A frame where the fit itself fails loses the whole
group and is reported in :attr:`TrackResult.rigid_failed`. ``TrackerParams(rigid_check=False)``
is the tracker as it was before the check.

:func:`hmamp.motion.gaps.fill_gaps` then interpolates short gaps and refuses long ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import cv2
import numpy as np

from hmamp.errors import UserError
from hmamp.motion.gaps import GapReport, fill_gaps, frames_text, lost_runs  # noqa: F401 (re-exported)
from hmamp.motion.rigid import Similarity, check_rigid, fit_similarity, template_search


@dataclass
class TrackerParams:
    window: int = 15  # px, LK window side (odd)
    levels: int = 3  # pyramid levels above the full image
    fb_threshold: float = 1.0  # px, forward–backward disagreement that counts as lost
    ncc_threshold: float = 0.5  # patch similarity to the last good patch, below = lost
    reacquire_ncc: float = 0.85  # stricter similarity to take a lost point back
    min_texture: float = 1e-3  # smallest eigenvalue of the patch structure tensor (grey levels / 255)^2
    iterations: int = 40
    predict_acceleration: bool = True
    fine_levels: tuple[int, ...] = (0, 1)
    rigid_check: bool = True  # check rigid groups' points against each other (False: the old tracker)
    rigid_tol: float = 2.0  # px, a group point farther than this from the group's fit is rejected...
    rigid_tol_frac: float = 0.03  # ...or this fraction of the group's size, if larger (perspective)
    recover: tuple[str, ...] = ("lk", "template")  # how a rejected point is looked for again
    search_radius: int = 10  # px around the fit's prediction, template search
    lost_radius: int = 24  # px around the extrapolated fit's prediction per frame lost, when LK lost the group
    redetect_spins: tuple[float, ...] = (0.0, -20.0, 20.0, -40.0, 40.0)  # deg of extra tool turn tried then
    template_ncc: float = 0.7  # smallest correlation of a template match
    anchor: bool = True  # refine group points by the first frame's patch (stops LK's drift)
    anchor_radius: int = 3  # px
    anchor_ncc: float = 0.8  # smallest correlation with the first-frame patch for a group point to count
    anchor_keep: float = 0.5  # px, LK's point is kept where the first-frame patch's match is this close
    smears: tuple[float, ...] = (0.3, 0.6)  # motion blurs tried on the patch: fractions of a frame's move


def to_gray(frame: np.ndarray) -> np.ndarray:
    return frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)


def patch_texture(gray: np.ndarray, point: np.ndarray, window: int) -> float:
    """Smallest eigenvalue of the structure tensor of the patch around ``point`` (0 = flat)."""
    patch = cv2.getRectSubPix(gray, (window + 2, window + 2), (float(point[0]), float(point[1]))).astype(np.float64) / 255.0
    gx = np.diff(patch, axis=1)[:-1, :]
    gy = np.diff(patch, axis=0)[:, :-1]
    a, b, c = np.mean(gx * gx), np.mean(gx * gy), np.mean(gy * gy)
    return float(0.5 * (a + c - np.sqrt((a - c) ** 2 + 4 * b * b)))


def ncc(gray_a: np.ndarray, pa: np.ndarray, gray_b: np.ndarray, pb: np.ndarray, window: int) -> float:
    """Normalised cross-correlation of the two patches around ``pa`` and ``pb`` (sub-pixel)."""
    a = cv2.getRectSubPix(gray_a, (window, window), (float(pa[0]), float(pa[1]))).astype(np.float64)
    b = cv2.getRectSubPix(gray_b, (window, window), (float(pb[0]), float(pb[1]))).astype(np.float64)
    a -= a.mean()
    b -= b.mean()
    den = np.sqrt((a * a).sum() * (b * b).sum())
    return float((a * b).sum() / den) if den > 1e-9 else 0.0


class PointTracker:
    """Follows ``N`` points marked on the first frame, one frame at a time.

    ``groups``: lists of point indices that move as one rigid body in the image plane.
    """

    def __init__(self, first_frame: np.ndarray, points: np.ndarray, names: Sequence[str],
                 groups: Sequence[Sequence[int]] = (), params: TrackerParams | None = None,
                 where: str = "") -> None:
        self.p = params or TrackerParams()
        self.names = tuple(names)
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        gray = to_gray(first_frame)
        h, w = gray.shape
        self.size = (w, h)
        for name, q in zip(self.names, pts):
            if not (0 <= q[0] <= w - 1 and 0 <= q[1] <= h - 1):
                raise UserError(f"point {name!r} at ({q[0]:g}, {q[1]:g}) is outside the {w}x{h} frame", where)
            if patch_texture(gray, q, self.p.window) < self.p.min_texture:
                raise UserError(f"nothing to track at point {name!r} ({q[0]:g}, {q[1]:g}): the image is flat "
                                "there (no person, tool or marker?); mark a textured spot", where)
        self.group_of = {i: list(g) for g in groups for i in g}
        self.groups = [list(g) for g in groups if len(g) >= 3]  # rigid check needs >= 3 points
        self.t = 0
        self.history = [pts.copy()]  # positions per frame (NaN where lost)
        self.predicted = [pts.copy()]  # where the rigid fits put the group points (NaN: no fit)
        self.rejected = [np.zeros(len(pts), bool)]  # LK found it, the rigid check refused it
        self.rigid_failed = [""]  # per frame: why a group's fit failed ('' = none did)
        self.fits: list[list[Similarity | None]] = [[Similarity(1 + 0j, 0j) for _ in self.groups]]
        self.last_scale = [1.0 for _ in self.groups]
        self.group_size = [float(max(np.linalg.norm(pts[a] - pts[b]) for a in g for b in g)) for g in self.groups]
        self.ref_gray = [gray] * len(pts)  # last frame where each point was tracked
        self.first_gray = gray
        self.ref_t = np.zeros(len(pts), int)
        self.ref_pts = pts.copy()

    def _lk(self, src_gray: np.ndarray, dst_gray: np.ndarray, src: np.ndarray, guess: np.ndarray,
            levels: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """LK ``src -> dst`` from the guesses, then back; returns (found, status, fb error px)."""
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, self.p.iterations, 0.01)
        kw = dict(winSize=(self.p.window, self.p.window), maxLevel=levels, criteria=crit,
                  flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
        p0 = src.astype(np.float32).reshape(-1, 1, 2)
        p1, st1, _ = cv2.calcOpticalFlowPyrLK(src_gray, dst_gray, p0, guess.astype(np.float32).reshape(-1, 1, 2), **kw)
        back, st2, _ = cv2.calcOpticalFlowPyrLK(dst_gray, src_gray, p1, p0.copy(), **kw)
        fb = np.linalg.norm(back.reshape(-1, 2) - src.reshape(-1, 2), axis=1)
        return p1.reshape(-1, 2).astype(np.float64), (st1.ravel() == 1) & (st2.ravel() == 1), fb

    def _accept(self, i: int, q: np.ndarray, ok: bool, fb: float, gray: np.ndarray) -> bool:
        w, h = self.size
        r = self.p.window // 2
        inside = r <= q[0] <= w - 1 - r and r <= q[1] <= h - 1 - r
        if not (ok and inside and fb <= self.p.fb_threshold):
            return False
        # a point lost for a while may lock onto a look-alike (an occluder's corner): be stricter
        need = self.p.ncc_threshold if self.ref_t[i] == self.t - 1 else self.p.reacquire_ncc
        return ncc(self.ref_gray[i], self.ref_pts[i], gray, q, self.p.window) >= need

    def _search(self, idx: list[int], gray: np.ndarray, guesses: list[np.ndarray],
                found: dict[int, tuple[np.ndarray, float]]) -> None:
        """Try each guess ``(len(idx), 2)`` at a fine and a coarse pyramid; keep the lowest fb error.

        Coarse levels catch fast motion but blur neighbouring markers together; the fine level
        from a good guess (constant velocity, rigid group) does not.
        """
        if not idx:
            return
        src_gray = self.ref_gray[idx[0]]
        src = self.ref_pts[idx]
        for guess in guesses:
            for levels in sorted({*self.p.fine_levels, self.p.levels}):
                q, ok, fb = self._lk(src_gray, gray, src, guess, levels)
                for k, i in enumerate(idx):
                    if self._accept(i, q[k], bool(ok[k]), float(fb[k]), gray) and (i not in found or fb[k] < found[i][1]):
                        found[i] = (q[k], float(fb[k]))

    def _velocity_guess(self, idx: list[int]) -> np.ndarray:
        """Constant-velocity prediction from the last two frames (last position where unknown)."""
        now = self.ref_pts[idx]
        if len(self.history) < 2:
            return now
        step = now - self.history[-2][idx]
        guess = np.where(np.isfinite(step), now + step, now)
        if len(self.history) >= 3 and self.p.predict_acceleration:
            acc = step - (self.history[-2][idx] - self.history[-3][idx])
            guess = np.where(np.isfinite(acc), guess + acc, guess)
        return guess

    def _group_guess(self, i: int, found: dict[int, tuple[np.ndarray, float]]) -> np.ndarray | None:
        """Where point ``i`` went if it moved with its rigid group (None: no mate tracked)."""
        t0 = self.ref_t[i]
        mates = [j for j in self.group_of.get(i, []) if j != i and j in found
                 and np.isfinite(self.history[t0][j]).all()]
        if not mates:
            return None
        src = np.array([self.history[t0][j] for j in mates])
        dst = np.array([found[j][0] for j in mates])
        return fit_similarity(src, dst).apply(self.ref_pts[i][None])[0]

    def update(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Track into the next frame; returns ``(positions (N, 2) px, NaN where lost; fb error (N,) px)``."""
        gray = to_gray(frame)
        n = len(self.names)
        self.t += 1
        found: dict[int, tuple[np.ndarray, float]] = {}
        # 1. points tracked in the previous frame, batched: from there and from constant velocity
        alive = [i for i in range(n) if self.ref_t[i] == self.t - 1]
        if alive:
            self._search(alive, gray, [self.ref_pts[alive], self._velocity_guess(alive)], found)
        # 2. the rest (lost now or earlier): from the last good frame, at the last position and
        #    where the rigid group says the point went
        for i in range(n):
            if i in found:
                continue
            guesses = [self.ref_pts[i][None]]
            g = self._group_guess(i, found)
            if g is not None:
                guesses.append(g[None])
            self._search([i], gray, guesses, found)
        predicted = np.full((n, 2), np.nan)
        rejected = np.zeros(n, bool)
        why: list[str] = []
        fits: list[Similarity | None] = []
        for gi, g in enumerate(self.groups):
            fit = self._check_group(gi, g, gray, found, predicted, rejected, why) if self.p.rigid_check else None
            fits.append(fit)
        out = np.full((n, 2), np.nan)
        fb_all = np.full(n, np.inf)
        for i, (q, fb) in found.items():
            out[i] = q
            fb_all[i] = fb
            self.ref_gray[i] = gray
            self.ref_t[i] = self.t
            self.ref_pts[i] = q
        self.history.append(out)
        self.predicted.append(predicted)
        self.rejected.append(rejected)
        self.rigid_failed.append("; ".join(why))
        self.fits.append(fits)
        return out, fb_all

    def _check_group(self, gi: int, g: list[int], gray: np.ndarray, found: dict[int, tuple[np.ndarray, float]],
                     predicted: np.ndarray, rejected: np.ndarray, why: list[str]) -> Similarity | None:
        """Rigid check of group ``g`` on this frame's ``found`` points (edited in place); returns the fit.

        Points the fit rejects and points LK lost are looked for again: near the fit's prediction
        when at least three points agree, else (LK lost the group) near where the group's motion
        so far says they went, with a wider template search, and the whole group is checked again.
        """
        ref = self.history[0][g]
        tol = max(self.p.rigid_tol, self.p.rigid_tol_frac * self.group_size[gi])

        def current() -> np.ndarray:
            return np.array([found[i][0] if i in found else (np.nan, np.nan) for i in g])

        def keep_inliers(chk) -> None:
            for k, i in enumerate(g):
                if i in found and not chk.inlier[k]:
                    rejected[i] = True
                    del found[i]

        chk = check_rigid(ref, current(), tol, self.last_scale[gi])
        if chk.fit is not None and self.p.anchor:
            # LK follows the last frame and drifts; the first frame's patch, turned as the tool
            # turned, does not: a point it does not recognise is dropped, one it finds elsewhere moved
            for k, i in enumerate(g):
                if i in found:
                    q, score = template_search(self.first_gray, ref[k], gray, found[i][0], chk.fit.a,
                                               self.p.window, self.p.anchor_radius, self._smears(i, chk.predicted[k]))
                    if score < self.p.anchor_ncc:  # blurred beyond recognition, or not the marker
                        del found[i]
                        rejected[i] = True
                    elif np.linalg.norm(q - found[i][0]) > self.p.anchor_keep:  # LK drifted
                        found[i] = (q, found[i][1])
                    # else LK agrees, and is the more precise (template peaks are parabola fits)
            chk = check_rigid(ref, current(), tol, self.last_scale[gi])
        keep_inliers(chk)
        if chk.fit is not None and chk.inlier.sum() >= 3:
            for k, i in enumerate(g):
                if i not in found:
                    q = self._recover(i, gi, chk.predicted[k], chk.fit, gray, tol)
                    if q is not None:
                        found[i] = (q, 0.0)
        else:
            guess = self._extrapolate(gi) or chk.fit
            if guess is not None and "template" in self.p.recover:
                chk = self._redetect(gi, g, guess, gray, found, tol)
                keep_inliers(chk)
            if chk.fit is None:
                why.append(chk.failed)
                return None
        have = [k for k, i in enumerate(g) if i in found]
        fit = fit_similarity(ref[have], current()[have]) if len(have) >= 2 else chk.fit
        predicted[g] = fit.apply(ref)
        self.last_scale[gi] = fit.scale
        return fit

    def _recover(self, i: int, gi: int, guess: np.ndarray, fit: Similarity, gray: np.ndarray,
                 tol: float) -> np.ndarray | None:
        """Look for rejected or lost point ``i`` near ``guess`` (the rigid fit's prediction)."""
        for how in self.p.recover:
            if how == "lk":
                for levels in self.p.fine_levels:
                    q, ok, fb = self._lk(self.ref_gray[i], gray, self.ref_pts[i][None], guess[None], levels)
                    if np.linalg.norm(q[0] - guess) <= tol and self._accept(i, q[0], bool(ok[0]), float(fb[0]), gray):
                        return q[0]
            elif how == "template":
                q, score = self._template(i, gi, fit, self.history[0][i], gray, self.p.search_radius)
                if score >= self.p.template_ncc and np.linalg.norm(q - guess) <= tol:
                    return q
            else:
                raise ValueError(f"unknown recovery {how!r}")
        return None

    def _redetect(self, gi: int, g: list[int], guess: Similarity, gray: np.ndarray,
                  found: dict[int, tuple[np.ndarray, float]], tol: float):
        """Search for the lost members of group ``g`` around ``guess``, trying a few extra turns of
        the tool (the motion since the last good frame is uncertain); adds the best-agreeing set to
        ``found`` and returns its rigid check."""
        ref = self.history[0][g]
        lost_for = self.t - max(self.ref_t[i] for i in g)
        radius = min(self.p.lost_radius * lost_for, 2 * self.p.lost_radius)
        best, best_key, best_cand = None, None, None
        for spin in self.p.redetect_spins:
            cand = np.array([found[i][0] if i in found else (np.nan, np.nan) for i in g])
            turned = Similarity(guess.a * np.exp(1j * np.radians(spin)), guess.b)
            c = complex(np.mean(ref @ [1, 1j]))
            turned = Similarity(turned.a, guess.a * c + guess.b - turned.a * c)  # turn about the centre
            for k, i in enumerate(g):
                if i not in found:
                    q, score = self._template(i, gi, turned, ref[k], gray, radius)
                    if score >= self.p.anchor_ncc:  # as strict as the anchor: nothing else vouches
                        cand[k] = q
            chk = check_rigid(ref, cand, tol, self.last_scale[gi])
            key = (int(chk.inlier.sum()), -float(np.nansum(chk.residual[chk.inlier])))
            if best_key is None or key > best_key:
                best, best_key, best_cand = chk, key, cand
        for k, i in enumerate(g):
            if best.inlier[k] and i not in found:
                found[i] = (best_cand[k], 0.0)
        return best

    def _template(self, i: int, gi: int, fit: Similarity, ref_pt: np.ndarray, gray: np.ndarray,
                  radius: int) -> tuple[np.ndarray, float]:
        """Search for point ``i`` around ``fit``'s prediction with its first-frame patch turned by
        ``fit`` (drift-free, unlike the last good patch); (found px, score; -1 outside the frame)."""
        guess = fit.apply(ref_pt[None])[0]
        q, score = template_search(self.first_gray, self.history[0][i], gray, guess, fit.a, self.p.window, radius,
                                   self._smears(i, guess))
        w, h = self.size
        return q, score if 0 <= q[0] <= w - 1 and 0 <= q[1] <= h - 1 else -1.0

    def _smears(self, i: int, now: np.ndarray) -> tuple[np.ndarray, ...]:
        """Motion blurs to try on point ``i``'s patch: fractions of its move since the last frame."""
        step = now - self.predicted[-1][i]
        return tuple(e * step for e in self.p.smears) if np.isfinite(step).all() else ()

    def _extrapolate(self, gi: int) -> Similarity | None:
        """The group's fit now, continued at constant velocity from its last two good fits."""
        good = [(t, f[gi]) for t, f in enumerate(self.fits) if f[gi] is not None][-2:]
        if len(good) < 2:
            return None
        (t1, f1), (t2, f2) = good
        x = (self.t - t2) / (t2 - t1)
        a = complex(f2.a * (f2.a / f1.a) ** x)
        c = complex(np.mean(self.history[0][self.groups[gi]] @ [1, 1j]))
        c1, c2 = f1.a * c + f1.b, f2.a * c + f2.b
        return Similarity(a, c2 + (c2 - c1) * x - a * c)


@dataclass
class TrackResult:
    """Tracked positions of named points through a video."""

    names: tuple[str, ...]
    points: np.ndarray  # (T, N, 2) px, NaN where lost
    fb_error: np.ndarray  # (T, N) px forward–backward error (0 on frame 0, inf where LK failed)
    predicted: np.ndarray | None = None  # (T, N, 2) px where the rigid fits put group points (NaN: none)
    rejected: np.ndarray | None = None  # (T, N) bool: LK found the point, the rigid check refused it
    rigid_failed: tuple[str, ...] = ()  # (T,) why a rigid fit failed in that frame ('' = none did)

    @property
    def lost(self) -> np.ndarray:
        """``(T, N)`` bool: the point was not tracked in that frame."""
        return ~np.isfinite(self.points).all(axis=-1)


def track_frames(frames: Iterable[np.ndarray], points: np.ndarray, names: Sequence[str],
                 groups: Sequence[Sequence[int]] = (), params: TrackerParams | None = None,
                 where: str = "") -> TrackResult:
    """Track ``points (N, 2)`` marked on the first of ``frames`` through all of them."""
    it = iter(frames)
    first = next(it)
    tracker = PointTracker(first, points, names, groups, params, where)
    fbs = [np.zeros(len(names))]
    for frame in it:
        _, fb = tracker.update(frame)
        fbs.append(fb)
    return tracker_result(tracker, np.array(fbs))


def tracker_result(tracker: PointTracker, fb_error: np.ndarray) -> TrackResult:
    return TrackResult(tracker.names, np.array(tracker.history), fb_error, np.array(tracker.predicted),
                       np.array(tracker.rejected), tuple(tracker.rigid_failed))
