"""plan_streamed: chunks certified before they are handed on, joined at rest, never revised; on failure the motion
sent ends at rest at a certified configuration."""

import numpy as np
import pytest

from service.planner import PlanOptions
from service.planner.cost_functions import goal_lift
from service.planner.streaming import StreamOptions, plan_streamed
from service.planner.timing import TrajectoryOptions
from service.planner.validation import first_invalid_edge

from .conftest import VALIDATION, far_apart_queries


def check_chunks(scene, streamed, start, handed):
    """The laws every streamed plan keeps, whatever its outcome."""
    robot = scene.robot
    assert [c.index for c in streamed.chunks] == list(range(len(streamed.chunks)))
    assert handed == streamed.chunks  # handed on in order, never changed afterwards
    previous = None
    for chunk in streamed.chunks:
        t = chunk.trajectory
        assert first_invalid_edge(scene, chunk.waypoints, VALIDATION) is None
        np.testing.assert_array_equal(t.positions_rad[[0, -1]], chunk.waypoints[[0, -1]])
        np.testing.assert_array_equal(t.velocities_rad_s[[0, -1]], 0.0)
        assert np.all(np.diff(t.times_s) > 0)
        assert np.all(np.abs(t.velocities_rad_s) <= robot.velocity_limits_rad_s + 1e-9)
        assert np.all(np.abs(t.accelerations_rad_s2) <= robot.acceleration_limits_rad_s2 + 1e-9)
        if previous is None:
            np.testing.assert_array_equal(chunk.waypoints[0], start)
            assert t.times_s[0] == 0.0
        else:
            np.testing.assert_array_equal(chunk.waypoints[0], previous.waypoints[-1])
            assert t.times_s[0] == previous.trajectory.times_s[-1]
        previous = chunk
    if streamed.chunks:
        np.testing.assert_array_equal(streamed.stopped_at, streamed.chunks[-1].waypoints[-1])
        assert all(not c.ends_at_goal for c in streamed.chunks[:-1])


def test_streamed_plans_reach_the_goal_through_certified_chunks(planar2_scenes):
    rng = np.random.default_rng(21)
    for scene in planar2_scenes:
        for start, goal in far_apart_queries(scene, 3, rng):
            handed = []
            streamed = plan_streamed(scene, PlanOptions(timeout_ms=2000), start, goal, on_chunk=handed.append)
            result = streamed.result
            check_chunks(scene, streamed, start, handed)
            assert result.success and streamed.reached_goal and streamed.chunks[-1].ends_at_goal, result.message
            assert first_invalid_edge(scene, result.waypoints, VALIDATION) is None
            # the last row is the goal exactly (or its lift by whole turns), as POST /plan's is
            last = result.waypoints[-1]
            np.testing.assert_array_equal(goal_lift(last, goal, scene.robot.continuous_joints), last)
            np.testing.assert_array_equal(streamed.chunks[-1].trajectory.positions_rad[-1], last)
            rows = np.concatenate([streamed.chunks[0].waypoints] + [c.waypoints[1:] for c in streamed.chunks[1:]])
            np.testing.assert_array_equal(rows, result.waypoints)
            assert result.trajectory.duration_s == streamed.duration_s
            assert result.timings_ms.first_chunk <= result.timings_ms.total


def test_a_chunk_across_the_seam_stays_continuous(walled_scene):
    """Discs at (0, ±0.25): from θ1 = 2.0 to -2.0 the only way is across ±π; the rest is planned from the wrapped
    end of the first chunk and shifted back, so the rows never jump by 2π."""
    start, goal = np.array([2.0, 0.0]), np.array([-2.0, 0.0])
    handed = []
    streamed = plan_streamed(walled_scene, PlanOptions(timeout_ms=3000), start, goal,
                             stream=StreamOptions(first_descent_ms=0.5), on_chunk=handed.append)
    check_chunks(walled_scene, streamed, start, handed)
    assert streamed.result.success and streamed.reached_goal
    assert np.abs(np.diff(streamed.result.waypoints, axis=0)).max() < np.pi
    assert abs(streamed.result.waypoints[-1][0] - goal[0]) > 6  # the goal's lift by 2π


def test_a_failed_rest_leaves_the_motion_at_rest_at_the_end_of_what_was_sent(walled_scene):
    """θ1 = 0 and θ1 = π are in different components: a descent cut short (5 steps) commits a first chunk,
    then the rest fails; the motion sent ends at rest there, and the result has no path."""
    start, goal = np.array([0.0, 0.0]), np.array([np.pi - 1e-3, 0.0])
    handed = []
    streamed = plan_streamed(walled_scene, PlanOptions(timeout_ms=300), start, goal,
                             stream=StreamOptions(first_descent_ms=100, first_descent_steps=5), on_chunk=handed.append)
    check_chunks(walled_scene, streamed, start, handed)
    assert not streamed.result.success and not streamed.reached_goal
    assert len(streamed.result.waypoints) == 0
    assert len(streamed.chunks) >= 1, "the step cap cut the descent short: its certified prefix went out"
    assert "first chunk" in streamed.result.message


@pytest.mark.parametrize("scale", [0.3])
def test_chunks_honour_the_trajectory_options(planar2_scenes, scale):
    scene = planar2_scenes[0]
    start, goal = far_apart_queries(scene, 1, np.random.default_rng(3))[0]
    options = PlanOptions(timeout_ms=2000, trajectory=TrajectoryOptions(scale, scale, 0.02))
    streamed = plan_streamed(scene, options, start, goal)
    assert streamed.result.success
    for chunk in streamed.chunks:
        t = chunk.trajectory
        assert np.all(np.abs(t.velocities_rad_s) <= scale * scene.robot.velocity_limits_rad_s + 1e-9)
        assert np.diff(t.times_s).max() <= 0.02 + 1e-9


def test_a_stop_signal_cancels_the_streamed_plan(walled_scene):
    streamed = plan_streamed(walled_scene, PlanOptions(timeout_ms=5000), [0.0, 0.0], [np.pi - 1e-3, 0.0],
                             stop=lambda: True)
    assert str(streamed.result.status) == "cancelled" and not streamed.chunks


def test_without_smoothing_the_first_chunk_is_the_descent_as_it_went(planar2_scenes):
    scene = planar2_scenes[1]
    start, goal = far_apart_queries(scene, 1, np.random.default_rng(8))[0]
    handed = []
    streamed = plan_streamed(scene, PlanOptions(timeout_ms=2000, smooth=False), start, goal,
                             stream=StreamOptions(first_descent_steps=6), on_chunk=handed.append)
    check_chunks(scene, streamed, start, handed)
    first = streamed.chunks[0].waypoints
    steps = np.linalg.norm(np.diff(first, axis=0), axis=1)
    assert len(first) >= 3 and np.allclose(steps[:-1], 0.1), "descent steps of 0.1 rad, not shortcut"
