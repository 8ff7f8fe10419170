"""The compiled splat of a point cloud's distance grid (``grid_kernels.splat_cloud_clearance``, used by
``DistanceGrid`` for clouds) equals the reference sampling (``DistanceGrid._sample_reference``: coarse blocks, then
k-d tree queries) on random clouds, 2-D and 3-D, grid geometries and point radii."""

import numpy as np
import pytest

from service.collision.distance_grid import DistanceGrid
from service.collision.obstacles import ObstacleSet
from service.workspace import Workspace


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dim", [2, 3])
def test_the_splat_equals_the_reference_sampling(seed, dim):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-0.7, 0.7, (int(rng.integers(1, 3000)), dim))
    if seed % 2:  # clustered, with points on and beyond the grid's edges
        points = rng.normal(0.0, 0.25, points.shape) + rng.uniform(-0.5, 0.5, dim)
    obstacles = ObstacleSet(Workspace.from_points(points, dim=dim), float(rng.uniform(0.0, 0.03)))
    resolution, band = float(rng.uniform(0.015, 0.06)), float(rng.uniform(0.03, 0.2))
    lower = rng.uniform(-0.9, -0.4, dim)
    grid = DistanceGrid(obstacles, lower, lower + rng.uniform(0.6, 1.5, dim), resolution, band)
    reference = grid._sample_reference(obstacles)
    assert grid.values.shape == reference.shape == grid.shape
    np.testing.assert_array_equal(grid.values == band, reference == band)  # the same voxels inside the band
    np.testing.assert_allclose(grid.values, reference, rtol=0, atol=1e-12)
    assert (grid.values < band).any()


def test_a_point_deeper_than_the_band_inside_its_sphere_clamps_at_minus_the_band():
    obstacles = ObstacleSet(Workspace.from_points(np.zeros((1, 3))), 0.2)
    grid = DistanceGrid(obstacles, np.full(3, -0.5), np.full(3, 0.5), 0.05, 0.1)
    np.testing.assert_array_equal(grid.values, grid._sample_reference(obstacles))
    assert grid.values.min() == -0.1 and grid.values.max() == 0.1
