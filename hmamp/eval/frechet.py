"""Discrete Frechet distance between two sampled curves (similaritymeasures, Eiter & Mannila 1994)."""

from __future__ import annotations

import numpy as np
import similaritymeasures


def frechet_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Discrete Frechet distance between curves ``a (n, d)`` and ``b (m, d)``, in their units.

    ``d_F = min over monotone couplings of max ||a_i - b_j||`` (Euclidean): the leash a person
    and a dog need when each walks its own polyline forward from start to end, vertex to vertex.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1] or not len(a) or not len(b):
        raise ValueError(f"curves must be (n, d) and (m, d) with n, m >= 1; got {a.shape} and {b.shape}")
    return float(similaritymeasures.frechet_dist(a, b))
