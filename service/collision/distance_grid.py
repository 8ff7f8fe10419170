"""A voxel grid of obstacle clearances with certified lower and upper bounds anywhere in space.

Values are exact clearances at voxel centres, clamped at ``band_m``. Clearance is 1-Lipschitz, so for
a query c with nearest voxel centre v: clearance(c) ∈ [value(v) - |c - v|, value(v) + |c - v|]
(the upper bound is +inf where the value was clamped). Queries outside the grid use the nearest
boundary voxel: the bounds stay valid, only looser.
"""

from __future__ import annotations

import numpy as np

from service.collision.obstacles import ObstacleSet

_COARSE = 4  # coarse-pass stride, in voxels


class DistanceGrid:
    """Clearance samples on a regular grid.

    ``origin_m`` (dim,) is the centre of voxel (0, ..., 0); voxel i has centre origin + i * resolution.
    """

    def __init__(self, obstacles: ObstacleSet, lower_m: np.ndarray, upper_m: np.ndarray,
                 resolution_m: float, band_m: float) -> None:
        self.resolution_m = float(resolution_m)
        self.band_m = float(band_m)
        self.origin_m = np.asarray(lower_m, dtype=float)
        extent = np.asarray(upper_m, dtype=float) - self.origin_m
        self.shape = tuple(int(n) for n in np.ceil(extent / self.resolution_m).astype(int) + 1)
        self.values = self._sample(obstacles)
        self._strides = np.array([int(np.prod(self.shape[d + 1:])) for d in range(len(self.shape))])
        self._max_index = np.array(self.shape, dtype=float) - 1
        self._flat_values = self.values.reshape(-1)

    def _voxel_centres(self, resolution_m: float, shape: tuple[int, ...]) -> np.ndarray:
        axes = [self.origin_m[d] + np.arange(n) * resolution_m for d, n in enumerate(shape)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(shape))

    def _sample(self, obstacles: ObstacleSet) -> np.ndarray:
        """Clamped exact clearances at all voxel centres, skipping voxels a coarse pass proves far.

        A coarse grid (every ``_COARSE`` voxels) is sampled first; a fine voxel whose coarse neighbour's
        clearance minus their distance is at least the band is certainly beyond the band (Lipschitz).
        """
        centres = self._voxel_centres(self.resolution_m, self.shape)
        coarse_shape = tuple((n - 1) // _COARSE + 1 for n in self.shape)
        coarse_values = obstacles.clearance_within(
            self._voxel_centres(self.resolution_m * _COARSE, coarse_shape), np.inf).reshape(coarse_shape)
        fine_index = np.stack(np.meshgrid(*[np.arange(n) for n in self.shape], indexing="ij"), axis=-1)
        fine_index = fine_index.reshape(-1, len(self.shape))
        nearest = np.rint(fine_index / _COARSE).astype(np.intp)
        np.minimum(nearest, np.array(coarse_shape) - 1, out=nearest)
        separation = np.linalg.norm(fine_index - nearest * _COARSE, axis=1) * self.resolution_m
        lower = coarse_values[tuple(nearest.T)] - separation
        values = np.full(len(centres), self.band_m)
        near = lower < self.band_m
        values[near] = obstacles.clearance_within(centres[near], self.band_m)
        return values.reshape(self.shape)

    def bounds(self, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds (...,) on the clearance at centres (..., dim), in metres."""
        scaled = (centres - self.origin_m) * (1.0 / self.resolution_m)
        index = np.rint(scaled)
        np.clip(index, 0, self._max_index, out=index)
        scaled -= index
        offset = np.sqrt(np.einsum("...i,...i->...", scaled, scaled)) * self.resolution_m
        flat = (index @ self._strides.astype(float)).astype(np.intp)
        value = self._flat_values[flat]
        upper = np.where(value >= self.band_m, np.inf, value + offset)
        return value - offset, upper
