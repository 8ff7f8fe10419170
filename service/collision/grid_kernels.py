"""Compiled (numba: nopython, nogil, cached) sampling of a point cloud's distance grid.

The readable reference is ``DistanceGrid._sample_reference`` (a coarse pass over blocks, then a k-d tree query per
voxel near the cloud); ``tests/service/collision/test_grid_kernels.py`` holds both equal on random clouds. Here each
point visits the voxels within ``band + point_radius`` of it instead: for a gen3 2,048-point cloud about 25 ms
against about 120 ms of tree queries (docs/planner.md, "Compiled kernels").
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True)
def splat_cloud_clearance(points, point_radius, origin, resolution, band, values):
    """Lower values (nx, ny, nz), filled with ``band`` beforehand, to each voxel's clamped clearance from the
    cloud: min over points of max(|centre - p| - point_radius, -band), where it is below ``band`` (m).

    points (N, 3) m (z = 0 and nz = 1 for a 2-D grid); voxel (i, j, k) has centre origin (3,) + (i, j, k) ·
    resolution. A point farther than band + point_radius from a centre cannot lower it, so each point visits only
    the voxels of the box around it that holds every centre within that reach (one voxel wider on each side, so
    that no rounding of the division leaves one out)."""
    reach = band + point_radius
    reach_squared = reach * reach
    top = values.shape
    for p in range(points.shape[0]):
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        low_i = max(math.ceil((px - reach - origin[0]) / resolution) - 1, 0)
        high_i = min(math.floor((px + reach - origin[0]) / resolution) + 1, top[0] - 1)
        low_j = max(math.ceil((py - reach - origin[1]) / resolution) - 1, 0)
        high_j = min(math.floor((py + reach - origin[1]) / resolution) + 1, top[1] - 1)
        low_k = max(math.ceil((pz - reach - origin[2]) / resolution) - 1, 0)
        high_k = min(math.floor((pz + reach - origin[2]) / resolution) + 1, top[2] - 1)
        for i in range(low_i, high_i + 1):
            dx = origin[0] + i * resolution - px
            for j in range(low_j, high_j + 1):
                dy = origin[1] + j * resolution - py
                for k in range(low_k, high_k + 1):
                    dz = origin[2] + k * resolution - pz
                    squared = dx * dx + dy * dy + dz * dz
                    if squared < reach_squared:  # else its clearance is at least band: nothing to lower
                        clearance = max(math.sqrt(squared) - point_radius, -band)
                        if clearance < values[i, j, k]:
                            values[i, j, k] = clearance
