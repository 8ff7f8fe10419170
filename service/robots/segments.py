"""Vectorised closest distance between line segments (capsule-capsule tests)."""

from __future__ import annotations

import numpy as np

_EPS = 1e-20  # squared length (m^2): segments shorter than 1e-10 m are points


def segment_distances(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distances (...,) between segments [p1, q1] and [p2, q2], all (..., 3); segments under 1e-10 m are points.

    Closest points by the clamped parametric method (Ericson, Real-Time Collision Detection, 5.1.9).
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    safe_a = np.where(a > _EPS, a, 1.0)
    safe_e = np.where(e > _EPS, e, 1.0)
    denom = a * e - b * b
    not_parallel = denom > _EPS * np.maximum(a * e, _EPS)
    s = np.where(not_parallel, np.clip((b * f - c * e) / np.where(not_parallel, denom, 1.0), 0, 1), 0.0)
    t = (b * s + f) / safe_e
    s = np.where(t < 0, np.clip(-c / safe_a, 0, 1), np.where(t > 1, np.clip((b - c) / safe_a, 0, 1), s))
    t = np.clip(t, 0, 1)
    # degenerate cases: first segment a point, second a point
    s = np.where(a > _EPS, s, 0.0)
    t = np.where(a > _EPS, np.where(e > _EPS, t, 0.0), np.clip(f / safe_e, 0, 1) * (e > _EPS))
    s = np.where((a > _EPS) & (e <= _EPS), np.clip(-c / safe_a, 0, 1), s)
    closest1 = p1 + d1 * s[..., None]
    closest2 = p2 + d2 * t[..., None]
    return np.linalg.norm(closest1 - closest2, axis=-1)
