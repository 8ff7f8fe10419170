"""time_parameterize_from_state: a spline timed from a moving state, exactly that state first, within the limits,
at rest at its end; None where no such timing exists."""

import numpy as np
import pytest

from service.planner import PlanningScene
from service.planner.timing import TrajectoryOptions, time_parameterize, time_parameterize_from_state
from service.robots import load_robot
from service.workspace import Circle, Workspace

from .conftest import VALIDATION

START, GOAL = np.array([0.3, -0.4]), np.array([1.6, 0.9])


@pytest.fixture(scope="module")
def open_scene(planar2_runtime):
    """One small disc far out of reach: every motion is free."""
    workspace = Workspace.from_primitives([Circle((1.9, 1.9), 0.02)])
    return PlanningScene.build(load_robot("planar2"), workspace, planar2_runtime)


def test_it_starts_exactly_at_the_moving_state_and_ends_at_rest(open_scene):
    scene = open_scene
    robot = scene.robot
    start, goal = START, GOAL
    rest = time_parameterize(scene, np.stack([start, goal]), VALIDATION, smooth=False)
    k = len(rest.times_s) // 3
    q, v = rest.positions_rad[k], rest.velocities_rad_s[k]
    assert np.any(v != 0)
    timed = time_parameterize_from_state(scene, np.stack([q, goal]), v, VALIDATION)
    assert timed is not None
    np.testing.assert_array_equal(timed.positions_rad[[0, -1]], [q, goal])
    np.testing.assert_array_equal(timed.velocities_rad_s[0], v)
    np.testing.assert_array_equal(timed.velocities_rad_s[-1], 0.0)
    assert timed.times_s[0] == 0.0 and np.all(np.diff(timed.times_s) > 0)
    assert np.all(np.abs(timed.velocities_rad_s) <= robot.velocity_limits_rad_s + 1e-9)
    assert np.all(np.abs(timed.accelerations_rad_s2) <= robot.acceleration_limits_rad_s2 + 1e-9)
    # the samples follow the velocity: a finite difference after the first sample agrees with it
    step = (timed.positions_rad[1] - timed.positions_rad[0]) / (timed.times_s[1] - timed.times_s[0])
    np.testing.assert_allclose(step, v, atol=0.05 * np.abs(v).max())


def test_a_start_faster_than_the_scaled_limits_has_no_timing(open_scene):
    scene = open_scene
    start, goal = START, GOAL
    fast = 0.9 * scene.robot.velocity_limits_rad_s * np.sign(goal - start)
    why = []
    assert time_parameterize_from_state(scene, np.stack([start, goal]), fast, VALIDATION,
                                        TrajectoryOptions(velocity_scale=0.5), why=why) is None
    assert why == ["limits"]


def test_a_start_that_cannot_brake_before_a_short_path_ends_has_no_timing(open_scene):
    """0.9 of the velocity limit and 1 mrad to go: no deceleration within the limits stops in time."""
    scene = open_scene
    robot = scene.robot
    start = START
    direction = np.array([1.0, 0.0])
    v = 0.9 * robot.velocity_limits_rad_s * direction
    why = []
    assert time_parameterize_from_state(scene, np.stack([start, start + 1e-3 * direction]), v, VALIDATION,
                                        why=why) is None
    assert len(why) == 1 and why[0] in ("no_timing", "limits")


def test_a_spline_into_an_obstacle_has_no_timing(planar2_runtime):
    """The same motion with a disc on the way: the FCL check turns it down."""
    workspace = Workspace.from_primitives([Circle((0.0, 0.5), 0.08)])
    scene = PlanningScene.build(load_robot("planar2"), workspace, planar2_runtime)
    assert np.any(scene.exact.check(np.linspace(START, GOAL, 50)))
    why = []
    assert time_parameterize_from_state(scene, np.stack([START, GOAL]), 0.1 * (GOAL - START), VALIDATION,
                                        why=why) is None
    assert why == ["collides"]
