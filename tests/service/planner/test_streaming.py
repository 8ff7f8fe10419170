"""plan_streamed: chunks certified before they are handed on, each ending at rest; a later chunk replaces the previous
one's tail from a switch time with the same position and velocity there, or joins at rest where it cannot; on
failure the motion sent ends at rest at a certified configuration."""

import time

import numpy as np
import pytest

from service.collision.motion import MotionResolution, check_motions_validated
from service.planner import PlanOptions, streaming
from service.planner.cost_functions import goal_lift, wrapped_difference
from service.planner.options import JOIN_MODES, InvalidPlanOptionsError
from service.planner.result import Trajectory
from service.planner.streaming import Join, StreamOptions, executed, plan_streamed
from service.planner.timing import TrajectoryOptions, time_parameterize
from service.planner.validation import first_invalid_edge

from .conftest import VALIDATION, far_apart_queries


def fcl_free_between(scene, positions, substeps=16):
    """An independent check: FCL (the exact checker alone, no fast checker, no validation code) at ``substeps``
    points of every straight motion between consecutive rows of ``positions`` (S, dof)."""
    fractions = np.linspace(0.0, 1.0, substeps, endpoint=False)
    dense = (positions[:-1, None] + fractions[None, :, None] * np.diff(positions, axis=0)[:, None]).reshape(
        -1, positions.shape[1])
    dense = np.concatenate([dense, positions[-1:]])
    cont = np.asarray(scene.robot.continuous_joints, dtype=bool)  # past ±π on continuous joints: the same pose
    dense[:, cont] = np.mod(dense[:, cont] + np.pi, 2 * np.pi) - np.pi
    return not np.any(scene.exact.check(dense))


def detour_queries(scene, count, rng):
    """Far-apart queries whose straight motion collides, so that the descent's direct first try does not answer
    them in one chunk and the stream has joins to make."""
    continuous = np.asarray(scene.robot.continuous_joints, dtype=bool)
    pairs = far_apart_queries(scene, 24 * count, rng)
    starts = np.array([s for s, _ in pairs])
    ends = np.array([s + wrapped_difference(s, g, continuous) for s, g in pairs])
    blocked = check_motions_validated(scene.fast, starts, ends, MotionResolution())
    detours = [pair for pair, hit in zip(pairs, blocked, strict=True) if hit]
    assert len(detours) >= count
    return detours[:count]


def check_chunks(scene, streamed, start, handed, limits=None):
    """The laws every streamed plan keeps, whatever its outcome."""
    robot = scene.robot
    v_limits, a_limits = limits or (robot.velocity_limits_rad_s, robot.acceleration_limits_rad_s2)
    assert [c.index for c in streamed.chunks] == list(range(len(streamed.chunks)))
    assert handed == streamed.chunks  # handed on in order, never changed afterwards
    previous = None
    for chunk in streamed.chunks:
        t = chunk.trajectory
        assert fcl_free_between(scene, t.positions_rad)
        np.testing.assert_array_equal(t.positions_rad[[0, -1]], chunk.waypoints[[0, -1]])
        np.testing.assert_array_equal(t.velocities_rad_s[-1], 0.0)  # stop-safe: every chunk ends at rest
        assert np.all(np.diff(t.times_s) > 0)
        assert np.all(np.abs(t.velocities_rad_s) <= v_limits + 1e-9)
        assert np.all(np.abs(t.accelerations_rad_s2) <= a_limits + 1e-9)
        if previous is None:
            assert chunk.join == Join.START and chunk.replaces_from_s is None
            np.testing.assert_array_equal(chunk.waypoints[0], start)
            np.testing.assert_array_equal(t.velocities_rad_s[0], 0.0)
            assert t.times_s[0] == 0.0
        elif chunk.join == Join.VELOCITY:  # the previous trajectory's sample at the switch time, exactly
            p = previous.trajectory
            k = int(np.searchsorted(p.times_s, chunk.replaces_from_s))
            assert t.times_s[0] == chunk.replaces_from_s == p.times_s[k] and p.times_s[0] < t.times_s[0] < p.times_s[-1]
            np.testing.assert_array_equal(t.positions_rad[0], p.positions_rad[k])
            np.testing.assert_array_equal(t.velocities_rad_s[0], p.velocities_rad_s[k])
            assert np.any(t.velocities_rad_s[0] != 0) and chunk.fallback is None
        else:
            assert chunk.join == Join.AT_REST and chunk.replaces_from_s is None
            np.testing.assert_array_equal(chunk.waypoints[0], previous.waypoints[-1])
            np.testing.assert_array_equal(t.velocities_rad_s[0], 0.0)
            assert t.times_s[0] == previous.trajectory.times_s[-1]
        previous = chunk
    if streamed.chunks:
        np.testing.assert_array_equal(streamed.stopped_at, streamed.chunks[-1].waypoints[-1])
        assert all(not c.ends_at_goal for c in streamed.chunks[:-1])
        motion = executed(streamed.chunks)  # what a controller executes: continuous in position and velocity
        assert np.all(np.diff(motion.times_s) > 0)
        assert motion.times_s[-1] == streamed.duration_s
        assert fcl_free_between(scene, motion.positions_rad)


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
    handed = []
    streamed = plan_streamed(scene, options, start, goal, on_chunk=handed.append)
    assert streamed.result.success
    robot = scene.robot
    check_chunks(scene, streamed, start, handed,
                 (scale * robot.velocity_limits_rad_s, scale * robot.acceleration_limits_rad_s2))
    for chunk in streamed.chunks:
        assert np.diff(chunk.trajectory.times_s).max() <= 0.02 + 1e-9


def test_a_stop_signal_cancels_the_streamed_plan(walled_scene):
    streamed = plan_streamed(walled_scene, PlanOptions(timeout_ms=5000), [0.0, 0.0], [np.pi - 1e-3, 0.0],
                             stop=lambda: True)
    assert str(streamed.result.status) == "cancelled" and not streamed.chunks


def test_without_smoothing_the_first_chunk_is_the_descent_as_it_went(planar2_scenes):
    scene = planar2_scenes[1]
    start, goal = far_apart_queries(scene, 1, np.random.default_rng(8))[0]
    handed = []
    streamed = plan_streamed(scene, PlanOptions(timeout_ms=2000, smooth=False), start, goal,
                             stream=StreamOptions(first_descent_steps=6, first_chunk_edges=None),
                             on_chunk=handed.append)
    check_chunks(scene, streamed, start, handed)
    first = streamed.chunks[0].waypoints
    steps = np.linalg.norm(np.diff(first, axis=0), axis=1)
    assert len(first) >= 3 and np.allclose(steps[:-1], 0.1), "descent steps of 0.1 rad, not shortcut"


def _streamed_detours(scenes):
    """Streamed plans (4 first descent steps) of two detour queries per scene (seed 5), each chunk checked."""
    rng = np.random.default_rng(5)
    for scene in scenes:
        for start, goal in detour_queries(scene, 2, rng):
            handed = []
            streamed = plan_streamed(scene, PlanOptions(timeout_ms=2000), start, goal,
                                     stream=StreamOptions(first_descent_steps=4), on_chunk=handed.append)
            check_chunks(scene, streamed, start, handed)
            yield streamed


def test_later_chunks_carry_the_velocity_across_their_joins(planar2_scenes):
    """Planar2 plans finish long before the first chunk's motion ends: the rest replaces its tail, moving."""
    joins = {Join.VELOCITY: 0, Join.AT_REST: 0}
    for streamed in _streamed_detours(planar2_scenes):
        assert streamed.reached_goal
        joins[Join.VELOCITY] += streamed.velocity_joins
        joins[Join.AT_REST] += streamed.rest_joins
        motion = executed(streamed.chunks)
        np.testing.assert_array_equal(motion.velocities_rad_s[[0, -1]], 0.0)
    assert joins[Join.VELOCITY] >= 3 and joins[Join.VELOCITY] > joins[Join.AT_REST], joins


def test_a_rest_that_comes_too_late_for_a_switch_joins_at_rest_and_says_why(planar2_scenes):
    """A switch lead longer than any chunk: no switch time is left, so every later chunk goes on at rest."""
    scene = planar2_scenes[0]
    start, goal = detour_queries(scene, 1, np.random.default_rng(3))[0]
    handed = []
    streamed = plan_streamed(scene, PlanOptions(timeout_ms=2000), start, goal,
                             stream=StreamOptions(first_descent_steps=4, switch_lead_s=100.0), on_chunk=handed.append)
    check_chunks(scene, streamed, start, handed)
    assert streamed.reached_goal and len(streamed.chunks) >= 2 and streamed.velocity_joins == 0
    assert all("switch time" in c.fallback for c in streamed.chunks[1:])


@pytest.mark.parametrize("slow_approach", [True, False])
def test_a_rest_planned_late_still_carries_the_velocity_after_a_slow_approach(planar2_scenes, monkeypatch,
                                                                              slow_approach):
    """The rest is held back 0.6 s (longer than the first chunk's plain motion): with the slow approach (allowed
    down to 2 % of the edge's top speed, as planar2's short first chunk needs) the first chunk is still moving then
    and the rest replaces its tail with the velocity; without it the robot has stopped and the rest joins at rest,
    saying why."""
    scene = planar2_scenes[0]
    start, goal = detour_queries(scene, 1, np.random.default_rng(3))[0]
    real_plan = streaming.Planner.plan

    def late_plan(self, *args, **kwargs):
        time.sleep(0.6)
        return real_plan(self, *args, **kwargs)

    monkeypatch.setattr(streaming.Planner, "plan", late_plan)
    handed = []
    streamed = plan_streamed(scene, PlanOptions(timeout_ms=2000), start, goal,
                             stream=StreamOptions(first_descent_ms=100, first_descent_steps=4,
                                                  slow_approach=slow_approach, approach_min_speed=0.02),
                             on_chunk=handed.append)
    check_chunks(scene, streamed, start, handed)
    assert streamed.reached_goal and len(streamed.chunks) >= 2
    first = streamed.chunks[0]
    plain = time_parameterize(scene, first.waypoints, PlanOptions().validation, smooth=False)
    if slow_approach:
        assert first.trajectory.duration_s > 0.6 + StreamOptions().switch_lead_s > plain.duration_s
        assert streamed.rest_joins == 0 and streamed.chunks[1].join == Join.VELOCITY
        assert streamed.chunks[1].replaces_from_s > 0.6
    else:
        np.testing.assert_array_equal(first.trajectory.times_s, plain.times_s)
        assert streamed.chunks[1].join == Join.AT_REST and "switch time" in streamed.chunks[1].fallback


def test_a_first_chunk_short_of_the_goal_is_one_edge_and_the_rest_of_its_prefix_goes_on_moving(planar2_scenes):
    """Unshortcut (smooth off), a 6-step prefix has corners; the first chunk covers its first edge only (a chunk timed
    at its waypoints rests at each corner), and the later chunks take the prefix's other rows on with the velocity."""
    scene = planar2_scenes[1]
    start, goal = far_apart_queries(scene, 1, np.random.default_rng(8))[0]
    handed = []
    streamed = plan_streamed(scene, PlanOptions(timeout_ms=2000, smooth=False), start, goal,
                             stream=StreamOptions(first_descent_steps=6), on_chunk=handed.append)
    check_chunks(scene, streamed, start, handed)
    assert streamed.reached_goal and not streamed.chunks[0].ends_at_goal
    assert len(streamed.chunks[0].waypoints) == 2
    np.testing.assert_array_equal(streamed.chunks[0].waypoints, streamed.result.waypoints[:2])
    assert streamed.velocity_joins >= 1 and streamed.rest_joins == 0
    motion = executed(streamed.chunks)
    assert not np.any(np.all(motion.velocities_rad_s[1:-1] == 0.0, axis=1)), "no rest before the goal"


def test_with_joins_at_rest_every_join_is_at_rest(planar2_scenes):
    scene = planar2_scenes[1]
    start, goal = far_apart_queries(scene, 1, np.random.default_rng(4))[0]
    handed = []
    streamed = plan_streamed(scene, PlanOptions(timeout_ms=2000, joins=Join.AT_REST), start, goal,
                             stream=StreamOptions(first_descent_steps=4), on_chunk=handed.append)
    check_chunks(scene, streamed, start, handed)
    assert streamed.velocity_joins == 0 and all(c.fallback is None for c in streamed.chunks)


def test_join_modes_are_the_plan_options():
    assert (Join.VELOCITY, Join.AT_REST) == JOIN_MODES and PlanOptions().joins == Join.VELOCITY
    for bad in ("rest", "", None, 1):
        with pytest.raises(InvalidPlanOptionsError, match="joins must be one of velocity, at_rest"):
            PlanOptions(joins=bad)


def test_stream_options_outside_their_ranges_are_refused():
    for bad in ({"first_chunk_edges": 0}, {"first_chunk_edges": True}, {"first_chunk_edges": 1.5},
                {"approach_min_speed": 0.0}, {"approach_min_speed": 1.5}):
        with pytest.raises(InvalidPlanOptionsError, match=f"StreamOptions.{next(iter(bad))}"):
            StreamOptions(**bad)


def test_switch_candidates_go_from_the_earliest_into_the_final_braking():
    times = np.linspace(0.0, 1.0, 11)
    speed = np.array([0.0, 0.4, 0.8, 0.9, 0.9, 0.9, 0.8, 0.5, 0.3, 0.1, 0.0])
    trajectory = Trajectory(times, np.zeros((11, 2)), np.stack([speed, speed / 2], axis=1), np.zeros((11, 2)), "t")
    assert streaming._braking_from_s(trajectory) == times[3]  # the last peak: the speed never rises again
    assert streaming._switch_candidates(trajectory, np.arange(2, 10), speed) == [2, 7, 9]  # 0.9 × 0.6, × 0.3
    assert streaming._switch_candidates(trajectory, np.arange(8, 10), speed) == [8, 9]
    assert streaming._switch_candidates(trajectory, np.array([9]), speed) == [9]


def test_a_switch_time_that_fails_is_retried_later_with_the_velocity_carried(planar2_scenes, monkeypatch):
    """The first timing from every switch state fails: later switch times (in the previous chunk's final braking)
    still carry the velocity, keeping every law of the chunks."""
    calls, switches = [0], []
    real_timing, real_replacement = streaming.time_parameterize_from_state, streaming._Chunker._replacement

    def replacement(self, path, began):
        calls[0] = 0
        out = real_replacement(self, path, began)
        if not isinstance(out, str):
            switches.append((out[3], self.chunks[-1].trajectory))
        return out

    def fails_at_the_earliest(scene, knots, start_velocity, *args, **kwargs):
        calls[0] += 1  # the earliest switch time's two tries (knot spacings) fail
        return None if calls[0] <= 2 else real_timing(scene, knots, start_velocity, *args, **kwargs)

    monkeypatch.setattr(streaming, "time_parameterize_from_state", fails_at_the_earliest)
    monkeypatch.setattr(streaming._Chunker, "_replacement", replacement)
    joins = {Join.VELOCITY: 0, Join.AT_REST: 0}
    for streamed in _streamed_detours(planar2_scenes):
        joins[Join.VELOCITY] += streamed.velocity_joins
        joins[Join.AT_REST] += streamed.rest_joins
    assert joins[Join.VELOCITY] >= 2 and len(switches) == joins[Join.VELOCITY], joins
    for t_k, previous in switches:  # in the previous chunk's final braking, not at its earliest switch time
        assert t_k >= streaming._braking_from_s(previous)
