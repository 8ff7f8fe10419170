"""A voxel grid of obstacle clearances with certified lower and upper bounds anywhere in space.

Values are exact clearances at voxel centres, clamped to [-band_m, band_m] (voxels deep inside obstacles are
not evaluated). Clearance is 1-Lipschitz, so for a query c with nearest voxel centre v:
clearance(c) ∈ [value(v) - |c - v|, value(v) + |c - v|] (the upper bound is +inf where the value was clamped
at +band_m, the lower bound -inf where it was clamped at -band_m). Queries outside the grid use the nearest
boundary voxel: the bounds stay valid, only looser.
"""

from __future__ import annotations

import mmap
import os
import threading
from dataclasses import dataclass

import numpy as np

from service.collision.grid_kernels import splat_cloud_clearance
from service.collision.obstacles import ObstacleSet

_BLOCK = 4  # voxels per axis of a coarse-pass block
_TEMPLATE_MIN_BYTES = 1 << 20  # smaller grids are filled with np.full
_TEMPLATES: dict[tuple[int, float], int] = {}  # (voxels, band) -> a memfd holding that many band values
_TEMPLATES_LOCK = threading.Lock()


def band_filled(size: int, band_m: float) -> np.ndarray:
    """A fresh writable float64 array (size,) whose every value is ``band_m``.

    A new grid's values are mostly ``+band_m`` (about 97 % of a gen3 grid's 1.1 M voxels), and writing 8.6 MB of
    fresh memory costs 10–25 ms on a VM (a fault per page) where the grid's own samples touch about 11 % of its
    pages. So on Linux a large array is a private (copy-on-write) mapping of a memory file filled with ``band_m``
    once per (size, band) in this process: pages the grid never writes stay shared with that file, each page
    written is copied first. Elsewhere, or when the mapping fails, ``np.full``.
    """
    nbytes = int(size) * 8
    if nbytes < _TEMPLATE_MIN_BYTES or not hasattr(os, "memfd_create"):
        return np.full(size, band_m)
    try:
        key = (int(size), float(band_m))
        with _TEMPLATES_LOCK:
            fd = _TEMPLATES.get(key)
            if fd is None:
                fd = os.memfd_create("c2g-distance-grid", os.MFD_CLOEXEC)
                os.ftruncate(fd, nbytes)
                with mmap.mmap(fd, nbytes) as shared:
                    filled = np.frombuffer(shared, dtype=np.float64)
                    filled[:] = band_m
                    del filled
                _TEMPLATES[key] = fd
        private = mmap.mmap(fd, nbytes, flags=mmap.MAP_PRIVATE, prot=mmap.PROT_READ | mmap.PROT_WRITE)
    except (OSError, ValueError):
        return np.full(size, band_m)
    return np.frombuffer(private, dtype=np.float64)


@dataclass(frozen=True)
class GridSamples:
    """A grid's sampled values, sparse: the voxels whose value is not ``+band_m`` (``index`` (K,) integers into the
    C-order flattened grid, int64 from ``samples()``, int32 as a stored record decodes them; ``values`` (K,)
    float64; either may be a read-only view), with the geometry they belong to. How a workspace's grid
    travels (the service's shared store) so that another process need not sample it again."""

    origin_m: tuple[float, ...]
    shape: tuple[int, ...]
    resolution_m: float
    band_m: float
    index: np.ndarray
    values: np.ndarray


class DistanceGrid:
    """Clearance samples on a regular grid.

    ``origin_m`` (dim,) is the centre of voxel (0, ..., 0); voxel i has centre origin + i * resolution.
    """

    def __init__(self, obstacles: ObstacleSet, lower_m: np.ndarray, upper_m: np.ndarray,
                 resolution_m: float, band_m: float, samples: GridSamples | None = None) -> None:
        """``samples``: values sampled earlier for these obstacles (``samples()`` of an equal grid), used when they
        describe exactly this grid (origin, shape, resolution, band) and are in range; else the grid is sampled."""
        self.resolution_m = float(resolution_m)
        self.band_m = float(band_m)
        self.origin_m = np.asarray(lower_m, dtype=float)
        extent = np.asarray(upper_m, dtype=float) - self.origin_m
        self.shape = tuple(int(n) for n in np.ceil(extent / self.resolution_m).astype(int) + 1)
        self.values = self._from_samples(samples)
        if self.values is None:
            self.values = self._sample(obstacles)
        self._strides = np.array([int(np.prod(self.shape[d + 1:])) for d in range(len(self.shape))])
        self._max_index = np.array(self.shape, dtype=float) - 1
        self._flat_values = self.values.reshape(-1)
        self._float_strides = self._strides.astype(float)

    def samples(self) -> GridSamples:
        """This grid's values, sparse (see GridSamples)."""
        flat = self.values.reshape(-1)
        index = np.flatnonzero(flat != self.band_m)
        return GridSamples(tuple(float(v) for v in self.origin_m), self.shape, self.resolution_m, self.band_m,
                           index.astype(np.int64), flat[index].copy())

    def _from_samples(self, samples: GridSamples | None) -> np.ndarray | None:
        if samples is None or (tuple(float(v) for v in self.origin_m), tuple(self.shape), self.resolution_m,
                               self.band_m) != (tuple(samples.origin_m), tuple(samples.shape), samples.resolution_m,
                                                samples.band_m):
            return None
        index, values = np.asarray(samples.index), np.asarray(samples.values, dtype=float)
        size = int(np.prod(self.shape))
        if (index.shape != values.shape or index.ndim != 1 or index.dtype.kind not in "iu"
                or (index.size and (index.min() < 0 or index.max() >= size))
                or not np.all(np.abs(values) <= self.band_m)):
            return None
        grid = band_filled(size, self.band_m)
        grid[index] = values
        return grid.reshape(self.shape)

    def _sample(self, obstacles: ObstacleSet) -> np.ndarray:
        """Clamped exact clearances at all voxel centres: a point cloud's by the compiled splat
        (``grid_kernels.splat_cloud_clearance``), primitives' by ``_sample_reference``."""
        if obstacles.uses_primitives:
            return self._sample_reference(obstacles)
        values = band_filled(int(np.prod(self.shape)), self.band_m)
        dim = len(self.shape)
        points = np.zeros((len(obstacles.points_m), 3))
        points[:, :dim] = obstacles.points_m
        origin = np.zeros(3)
        origin[:dim] = self.origin_m
        splat_cloud_clearance(points, obstacles.point_radius_m, origin, self.resolution_m, self.band_m,
                              values.reshape(self.shape + (1,) * (3 - dim)))
        return values.reshape(self.shape)

    def _sample_reference(self, obstacles: ObstacleSet) -> np.ndarray:
        """Clamped exact clearances at all voxel centres, skipping blocks a coarse pass proves far.

        The grid is cut into blocks of ``_BLOCK`` voxels per axis; the clearance at each block's centre
        is computed first. Every voxel of a block lies within 1.5 voxels per axis of that centre, so a
        block whose centre clearance exceeds the band by that distance is beyond the band (Lipschitz).
        """
        dim = len(self.shape)
        blocks_shape = tuple(-(-n // _BLOCK) for n in self.shape)
        block_index = np.stack(np.meshgrid(*[np.arange(n) for n in blocks_shape], indexing="ij"), -1).reshape(-1, dim)
        block_centres = self.origin_m + (block_index * _BLOCK + (_BLOCK - 1) / 2) * self.resolution_m
        reach = (_BLOCK - 1) / 2 * self.resolution_m * np.sqrt(dim)
        centre_clearance = obstacles.clearance_within(block_centres, self.band_m + reach)
        near = (centre_clearance - reach < self.band_m) & (centre_clearance + reach > -self.band_m)
        deep = centre_clearance + reach <= -self.band_m  # the whole block is inside obstacles by band_m or more
        within = np.stack(np.meshgrid(*[np.arange(_BLOCK)] * dim, indexing="ij"), -1).reshape(-1, dim)
        voxels = (block_index[near, None, :] * _BLOCK + within[None]).reshape(-1, dim)
        voxels = voxels[np.all(voxels < np.array(self.shape), axis=1)]
        values = band_filled(int(np.prod(self.shape)), self.band_m).reshape(self.shape)
        inside = (block_index[deep, None, :] * _BLOCK + within[None]).reshape(-1, dim)
        values[tuple(inside[np.all(inside < np.array(self.shape), axis=1)].T)] = -self.band_m
        values[tuple(voxels.T)] = np.maximum(
            obstacles.clearance_within(self.origin_m + voxels * self.resolution_m, self.band_m), -self.band_m)
        return values

    def bounds(self, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds (...,) on the clearance at centres (..., dim), in metres."""
        scaled = (centres - self.origin_m) * (1.0 / self.resolution_m)
        index = np.rint(scaled)
        np.clip(index, 0, self._max_index, out=index)
        scaled -= index
        offset = np.sqrt(np.einsum("...i,...i->...", scaled, scaled)) * self.resolution_m
        flat = index[..., -1]
        for axis in range(index.shape[-1] - 1):
            flat = flat + index[..., axis] * self._float_strides[axis]
        value = self._flat_values[flat.astype(np.intp)]
        upper = np.where(value >= self.band_m, np.inf, value + offset)
        lower = np.where(value <= -self.band_m, -np.inf, value - offset)
        return lower, upper
