"""Time parameterisation options: scaled limits and a fixed sampling interval, for both profiles."""

import numpy as np
import pytest

from service.collision.motion import MotionResolution, check_motions_validated
from service.planner import PlanningScene
from service.planner.timing import InvalidTrajectoryOptionsError, TrajectoryOptions, time_parameterize
from service.robots import load_robot
from service.workspace import Circle, Workspace

VALIDATION = MotionResolution(adaptive=False)
WAYPOINTS = np.array([[0.0, 0.0], [-2.0, 1.0], [-2.5, -0.5]])


@pytest.fixture(scope="module")
def open_scene():
    return PlanningScene.build(load_robot("planar2"), Workspace.from_primitives([Circle((0.9, 0.9), 0.05)]))


@pytest.mark.parametrize("smooth", [True, False])
@pytest.mark.parametrize("timing", [TrajectoryOptions(0.5, 0.25), TrajectoryOptions(sample_interval_s=0.05),
                                    TrajectoryOptions(0.3, 1.0, 0.1)])
def test_trajectories_stay_within_the_scaled_limits_and_sample_at_the_interval(open_scene, smooth, timing):
    robot = open_scene.robot
    full = time_parameterize(open_scene, WAYPOINTS, VALIDATION, smooth)
    trajectory = time_parameterize(open_scene, WAYPOINTS, VALIDATION, smooth, timing)
    assert trajectory.method == ("toppra-spline" if smooth else "stop-at-waypoints")
    v_limits, a_limits = timing.limits(robot)
    assert np.all(np.abs(trajectory.velocities_rad_s) <= v_limits + 1e-9)
    assert np.all(np.abs(trajectory.accelerations_rad_s2) <= a_limits + 1e-9)
    np.testing.assert_array_equal(trajectory.positions_rad[[0, -1]], WAYPOINTS[[0, -1]])
    np.testing.assert_array_equal(trajectory.velocities_rad_s[[0, -1]], 0.0)
    if timing.velocity_scale < 1 or timing.acceleration_scale < 1:
        assert trajectory.duration_s > full.duration_s * 1.2
    if timing.sample_interval_s is not None:
        steps = np.diff(trajectory.times_s)
        assert steps.max() <= timing.sample_interval_s + 1e-9
        # only the samples that end an edge (stop-at-waypoints) or the motion come off the grid
        assert (np.abs(steps - timing.sample_interval_s) < 1e-6).sum() >= len(steps) - len(WAYPOINTS)
    # a controller interpolating linearly between the samples stays free
    assert not check_motions_validated(open_scene.exact, trajectory.positions_rad[:-1],
                                       trajectory.positions_rad[1:], VALIDATION).any()


@pytest.mark.parametrize("bad", [{"velocity_scale": 0.0}, {"acceleration_scale": 1.5}, {"velocity_scale": -1.0},
                                 {"sample_interval_s": 0.0}])
def test_options_outside_their_ranges_are_refused(bad):
    with pytest.raises(InvalidTrajectoryOptionsError, match=next(iter(bad))):
        TrajectoryOptions(**bad)
