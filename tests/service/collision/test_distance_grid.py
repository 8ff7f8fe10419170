"""The clearance grid's bounds always contain the exact clearance."""

from dataclasses import replace

import numpy as np
import pytest

from service.collision.distance_grid import DistanceGrid, band_filled
from service.collision.obstacles import ObstacleSet
from service.workspace import Box, Circle, Cylinder, Sphere, Workspace


def _workspaces():
    boxes = Workspace.from_primitives([Box((0.3, 0.1, 0.2), (0.2, 0.3, 0.4), yaw_rad=0.4),
                                       Sphere((-0.4, 0.2, 0.5), 0.15)], n_points=800, seed=1)
    cloud = Workspace.from_points(boxes.points_m)
    circles = Workspace.from_primitives([Circle((0.4, 0.3), 0.1), Circle((-0.2, -0.6), 0.2)], n_points=500)
    cylinders = Workspace.from_primitives([Cylinder((0.3, -0.2, 0.3), 0.12, 0.5), Cylinder((-0.5, 0.4, 0.0), 0.2, 0.1)],
                                          n_points=600)
    return {"primitives": boxes, "points": cloud, "circles": circles, "cylinders": cylinders}


@pytest.mark.parametrize("kind", ["primitives", "points", "circles", "cylinders"])
def test_bounds_contain_exact_clearance_inside_and_outside_the_grid(kind):
    workspace = _workspaces()[kind]
    obstacles = ObstacleSet(workspace, point_radius_m=0.01)
    dim = workspace.dim
    grid = DistanceGrid(obstacles, np.full(dim, -0.8), np.full(dim, 0.8), resolution_m=0.03, band_m=0.12)
    rng = np.random.default_rng(2)
    queries = rng.uniform(-1.2, 1.2, size=(20000, dim))  # a third of them beyond the grid
    exact = obstacles.clearance(queries)
    lower, upper = grid.bounds(queries)
    assert np.all(lower <= exact + 1e-12)
    assert np.all(exact <= upper + 1e-12)
    # the bounds are informative near obstacles, not just -inf..inf
    inside = np.all(np.abs(queries) < 0.8, axis=1) & (exact < 0.1)
    assert np.median(upper[inside] - lower[inside]) <= 2 * 0.03 * np.sqrt(dim) / 2 + 1e-9


def test_values_are_exact_within_the_band_and_clamped_beyond():
    workspace = Workspace.from_primitives([Sphere((0.0, 0.0, 0.0), 0.2)], n_points=100)
    obstacles = ObstacleSet(workspace, point_radius_m=0.01)
    grid = DistanceGrid(obstacles, np.full(3, -0.6), np.full(3, 0.6), resolution_m=0.05, band_m=0.1)
    axes = [-0.6 + 0.05 * np.arange(n) for n in grid.shape]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    expected = np.clip(np.linalg.norm(centres, axis=1) - 0.2, -0.1, 0.1)
    np.testing.assert_allclose(grid.values.reshape(-1), expected, atol=1e-12)


def test_deep_inside_many_large_boxes_the_bounds_stay_certified():
    """Voxels deep inside obstacles are not evaluated (clamped at -band, lower bound -inf): the bounds hold."""
    rng = np.random.default_rng(3)
    boxes = [Box(tuple(rng.uniform(-0.5, 0.5, 3)), (0.8, 0.6, 0.7), yaw_rad=float(rng.uniform(0, 3)))
             for _ in range(12)]
    obstacles = ObstacleSet(Workspace.from_primitives(boxes, n_points=200), point_radius_m=0.01)
    grid = DistanceGrid(obstacles, np.full(3, -1.0), np.full(3, 1.0), resolution_m=0.04, band_m=0.08)
    assert (grid.values <= -0.08).any()
    queries = rng.uniform(-1.1, 1.1, (4000, 3))
    exact = obstacles.clearance(queries)
    lower, upper = grid.bounds(queries)
    assert np.all(lower <= exact + 1e-9) and np.all(exact <= upper + 1e-9)


def test_clearance_within_many_primitives_matches_the_direct_minimum():
    """Beyond a few primitives each is evaluated only near itself; the clamped values are the same."""
    rng = np.random.default_rng(4)
    primitives = [Box(tuple(rng.uniform(-1, 1, 3)), tuple(rng.uniform(0.02, 0.4, 3)), yaw_rad=float(rng.uniform(0, 3)))
                  for _ in range(30)] + [Sphere(tuple(rng.uniform(-1, 1, 3)), float(rng.uniform(0.02, 0.3)))
                                         for _ in range(30)]
    obstacles = ObstacleSet(Workspace.from_primitives(primitives, n_points=200), point_radius_m=0.01)
    centres = rng.uniform(-1.3, 1.3, (5000, 3))
    np.testing.assert_allclose(obstacles.clearance_within(centres, 0.1),
                               np.minimum(obstacles.clearance(centres), 0.1), atol=1e-12)


class _NoSampling(ObstacleSet):
    """Obstacles a grid must not ask: it was given its samples."""

    def clearance_within(self, centres, band_m):
        raise AssertionError("sampled again")


@pytest.mark.parametrize("kind", ["primitives", "circles"])
def test_a_grid_rebuilt_from_its_samples_is_the_same_grid_without_sampling(kind):
    workspace = _workspaces()[kind]
    dim, obstacles = workspace.dim, ObstacleSet(workspace, point_radius_m=0.01)
    geometry = (np.full(dim, -0.8), np.full(dim, 0.8), 0.03, 0.12)
    grid = DistanceGrid(obstacles, *geometry)
    samples = grid.samples()
    assert 0 < len(samples.index) < grid.values.size  # sparse: most voxels are +band
    again = DistanceGrid(_NoSampling(workspace, 0.01), *geometry, samples=samples)
    np.testing.assert_array_equal(again.values, grid.values)


def test_samples_of_another_grid_or_out_of_range_are_not_used():
    workspace = _workspaces()["primitives"]
    obstacles = ObstacleSet(workspace, point_radius_m=0.01)
    geometry = (np.full(3, -0.8), np.full(3, 0.8), 0.04, 0.12)
    grid = DistanceGrid(obstacles, *geometry)
    samples = grid.samples()
    other = DistanceGrid(obstacles, np.full(3, -0.8), np.full(3, 0.8), 0.05, 0.12, samples=samples)
    assert other.shape != grid.shape and np.abs(other.values).max() <= 0.12  # sampled itself, at its resolution
    for bad in (replace(samples, values=samples.values * 10), replace(samples, index=samples.index + grid.values.size)):
        np.testing.assert_array_equal(DistanceGrid(obstacles, *geometry, samples=bad).values, grid.values)
    with pytest.raises(AssertionError, match="sampled again"):
        DistanceGrid(_NoSampling(workspace, 0.01), *geometry, samples=replace(samples, band_m=0.13))


def test_band_filled_arrays_are_independent_copies_of_the_band():
    """Large arrays share a band-filled memory file copy-on-write: writes to one never show in another."""
    size = 300_000  # 2.4 MB: above the size filled with np.full
    first, second = band_filled(size, 0.25), band_filled(size, 0.25)
    assert first.flags.writeable and first.dtype == np.float64 and first.shape == (size,)
    np.testing.assert_array_equal(first, np.full(size, 0.25))
    first[::1000] = -1.0
    first[-1] = 3.0
    np.testing.assert_array_equal(second, np.full(size, 0.25))
    np.testing.assert_array_equal(band_filled(size, 0.25), np.full(size, 0.25))
    np.testing.assert_array_equal(band_filled(size, 0.5), np.full(size, 0.5))
    np.testing.assert_array_equal(band_filled(10, 0.25), np.full(10, 0.25))  # small: np.full
    del first
    assert float(second.sum()) == pytest.approx(0.25 * size)


@pytest.mark.parametrize("kind", ["primitives", "points"])
def test_a_large_grid_sampled_or_rebuilt_matches_a_dense_reference(kind):
    """A grid large enough for the copy-on-write fill: sampled, and rebuilt from its samples, value for value."""
    workspace = _workspaces()[kind]
    obstacles = ObstacleSet(workspace, point_radius_m=0.01)
    geometry = (np.full(3, -0.8), np.full(3, 0.8), 0.02, 0.12)
    grid = DistanceGrid(obstacles, *geometry)
    assert grid.values.nbytes > 1 << 20
    samples = grid.samples()
    reference = np.full(grid.values.size, 0.12)
    reference[samples.index] = samples.values
    np.testing.assert_array_equal(grid.values.reshape(-1), reference)
    again = DistanceGrid(_NoSampling(workspace, 0.01), *geometry, samples=samples)
    np.testing.assert_array_equal(again.values, grid.values)
    stored = replace(samples, index=samples.index.astype("<i4"), values=samples.values.copy())  # as a record
    stored.index.flags.writeable = stored.values.flags.writeable = False                      # decodes them
    np.testing.assert_array_equal(DistanceGrid(_NoSampling(workspace, 0.01), *geometry, samples=stored).values,
                                  grid.values)
    floats = replace(samples, index=samples.index.astype(float))
    np.testing.assert_array_equal(DistanceGrid(obstacles, *geometry, samples=floats).values, grid.values)
    again.values[0, 0, 0] = -0.12  # a grid's own copy: the others keep theirs
    assert grid.values[0, 0, 0] == reference[0] and DistanceGrid(obstacles, *geometry).values[0, 0, 0] == reference[0]
