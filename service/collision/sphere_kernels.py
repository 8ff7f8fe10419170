"""Compiled (numba) inner loop of the fast checker's dense sphere-pair groups (sphere-covered meshes)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def smallest_sphere_gaps(centres: np.ndarray, radii: np.ndarray, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Per configuration, the smallest gap (m) between spheres ``first`` (n,) and ``second`` (m,) -> (B,), for
    sphere centres (B, S, 3) and radii (S,): min over pairs of |c_i - c_j| - r_i - r_j."""
    out = np.empty(centres.shape[0])
    for row in range(centres.shape[0]):
        best = np.inf
        for i in first:
            xi, yi, zi, ri = centres[row, i, 0], centres[row, i, 1], centres[row, i, 2], radii[i]
            for j in second:
                dx, dy, dz = xi - centres[row, j, 0], yi - centres[row, j, 1], zi - centres[row, j, 2]
                reach = ri + radii[j] + best
                squared = dx * dx + dy * dy + dz * dz
                if reach > 0.0 and squared < reach * reach:  # only then can this pair lower the best gap
                    best = np.sqrt(squared) - ri - radii[j]
        out[row] = best
    return out


@njit(cache=True, nogil=True)
def smallest_point_segment_gaps(a: np.ndarray, b: np.ndarray, radii: np.ndarray, points: np.ndarray,
                                segments: np.ndarray) -> np.ndarray:
    """Per configuration, the smallest gap (m) between the spheres ``points`` (centres a) and the capsules
    ``segments`` (axes a -> b) -> (B,), for end points a, b (B, C, 3) and radii (C,)."""
    out = np.empty(a.shape[0])
    for row in range(a.shape[0]):
        best = np.inf
        for s in segments:
            ax, ay, az = a[row, s, 0], a[row, s, 1], a[row, s, 2]
            dx, dy, dz = b[row, s, 0] - ax, b[row, s, 1] - ay, b[row, s, 2] - az
            length2 = dx * dx + dy * dy + dz * dz
            for p in points:
                px, py, pz = a[row, p, 0] - ax, a[row, p, 1] - ay, a[row, p, 2] - az
                t = 0.0 if length2 <= 1e-20 else min(max((px * dx + py * dy + pz * dz) / length2, 0.0), 1.0)
                ex, ey, ez = px - t * dx, py - t * dy, pz - t * dz
                gap = np.sqrt(ex * ex + ey * ey + ez * ez) - radii[s] - radii[p]
                if gap < best:
                    best = gap
        out[row] = best
    return out
