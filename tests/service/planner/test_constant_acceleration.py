"""ConstantAccelerationTiming against toppra's ParametrizeConstAccel, whose arithmetic it vectorises."""

import numpy as np
import pytest
import toppra
from toppra.parametrizer import ParametrizeConstAccel

from service.planner.constant_acceleration import ConstantAccelerationTiming


def _random_timing(seed: int):
    rng = np.random.default_rng(seed)
    knots = rng.uniform(-2.0, 2.0, (int(rng.integers(2, 7)), int(rng.integers(1, 8))))
    path = toppra.SplineInterpolator(np.linspace(0.0, 1.0, len(knots)), knots)
    grid = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0.0, 1.0, int(rng.integers(1, 60)))]))
    grid = np.unique(grid)
    velocities = rng.uniform(0.0, 3.0, len(grid))
    velocities[0] = velocities[-1] = 0.0
    velocities[1:-1] = np.maximum(velocities[1:-1], 1e-3)
    return path, grid, velocities


@pytest.mark.parametrize("seed", range(25))
def test_positions_velocities_and_accelerations_match_toppra_at_any_time(seed):
    path, grid, velocities = _random_timing(seed)
    ours, toppras = ConstantAccelerationTiming(path, grid, velocities), ParametrizeConstAccel(path, grid, velocities)
    assert ours.duration == pytest.approx(toppras.duration, rel=1e-12)
    times = np.concatenate([np.linspace(0.0, ours.duration, 257),
                            np.random.default_rng(seed).uniform(0.0, ours.duration, 64)])
    positions, velocities_out, accelerations = ours.state(times)
    np.testing.assert_allclose(positions, toppras(times), atol=1e-12)
    np.testing.assert_allclose(ours.positions(times), positions, atol=0)
    for derivative, from_state in zip(ours.derivatives(times), (velocities_out, accelerations), strict=True):
        np.testing.assert_allclose(derivative, from_state, atol=0)
    np.testing.assert_allclose(velocities_out, toppras(times, 1), atol=1e-10)
    np.testing.assert_allclose(accelerations, toppras(times, 2), atol=1e-9)


def test_the_path_ends_at_its_last_grid_point_at_the_duration():
    path, grid, velocities = _random_timing(3)
    timing = ConstantAccelerationTiming(path, grid, velocities)
    s, s_dot, _ = timing.path_state(np.array([0.0, timing.duration]))
    assert s[0] == 0.0 and s[1] == pytest.approx(1.0, abs=1e-12) and s[1] <= 1.0
    assert s_dot[0] == 0.0 and s_dot[1] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("grid, velocities", [
    ([0.0], [0.0]),  # one grid point
    ([0.0, 0.5, 0.4, 1.0], [0.0, 1.0, 1.0, 0.0]),  # not increasing
    ([0.0, 0.5, 1.0], [0.0, 0.0, 1.0]),  # two neighbours at rest: no time to cover the piece between them
    ([0.0, 0.5, 1.0], [0.0, -1.0, 0.0]),  # negative
])
def test_a_grid_or_velocities_that_time_nothing_are_refused(grid, velocities):
    path = toppra.SplineInterpolator([0.0, 1.0], np.array([[0.0], [1.0]]))
    with pytest.raises(ValueError, match="increasing grid"):
        ConstantAccelerationTiming(path, np.array(grid), np.array(velocities))
