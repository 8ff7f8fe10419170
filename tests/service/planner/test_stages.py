"""The planner's stages alone: shortcutting, OMPL planners across the seam, time parameterisation, descent stops."""

import itertools
from dataclasses import fields

import numpy as np
import pytest

from service.collision.motion import MotionResolution, check_motions_validated, motion_step_counts
from service.planner import DescentOptions, PlanningScene
from service.planner.cost_functions import JointDistanceCost, LearnedCost, wrapped_difference
from service.planner.descent import Descent
from service.planner.repair import RepairOptions
from service.planner.result import PlannerName, PlanStatus, failed_plan, path_length_rad
from service.planner.sampling import SamplingPlanner
from service.planner.shortcut import ShortcutOptions, _points_at, shortcut
from service.planner.stages import InvalidPlanOptionsError, Stage, StageTimings
from service.planner.timing import (
    APPROACH_SAMPLE_S,
    InvalidTrajectoryOptionsError,
    SlowApproach,
    _stop_at_waypoints,
    time_parameterize,
)
from service.planner.validation import ValidationDeadline, first_invalid_edge
from service.robots import load_robot
from service.workspace import Circle, Workspace

VALIDATION = MotionResolution(adaptive=False)


@pytest.fixture(scope="module")
def open_scene():
    """One small disc far out: almost all of planar2's C-space is free."""
    return PlanningScene.build(load_robot("planar2"), Workspace.from_primitives([Circle((0.9, 0.9), 0.05)]))


def test_shortcut_straightens_a_zigzag_and_keeps_labels(open_scene):
    zigzag = np.array([[0.0, 0.0], [0.3, 0.4], [0.6, 0.0], [0.9, 0.4], [1.2, 0.0]])
    labels = ["c2g", "c2g", "rrtconnect", "rrtconnect"]
    short = shortcut(open_scene, zigzag, labels, ShortcutOptions(rounds=4), MotionResolution(), deadline=float("inf"))
    path, new_labels = short.waypoints, short.labels
    assert path_length_rad(path) < path_length_rad(zigzag)
    np.testing.assert_array_equal(path[[0, -1]], zigzag[[0, -1]])
    assert len(new_labels) == len(path) - 1 and set(new_labels) <= {"c2g", "rrtconnect", "shortcut"}
    assert not check_motions_validated(open_scene.exact, path[:-1], path[1:], VALIDATION).any()


@pytest.mark.parametrize("name", ["rrt", "rrtconnect"])
def test_ompl_planners_cross_the_seam_when_that_is_the_only_way(walled_scene, name):
    """Discs at (0, ±0.25) block θ1 from passing ±90°; from θ1 = 2.0 to -2.0 the way is through ±π."""
    planner = SamplingPlanner(walled_scene, name)
    start, goal = np.array([2.0, 0.0]), np.array([-2.0, 0.0])
    path = planner.solve(start, goal, 10.0)
    assert path is not None
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(wrapped_difference(path[-1], goal, np.array([True, True])), 0.0, atol=1e-12)
    assert abs(path[-1][0] - goal[0]) > 6  # ends at the lift -2 + 2π: it went across the seam
    assert not check_motions_validated(walled_scene.exact, path[:-1], path[1:], VALIDATION).any()


def test_stop_at_waypoints_follows_the_edges_within_limits(open_scene):
    robot = open_scene.robot
    waypoints = np.array([[0.0, 0.0], [1.0, 0.5], [1.5, -0.5]])
    trajectory = _stop_at_waypoints(open_scene, waypoints, VALIDATION)
    assert trajectory.method == "stop-at-waypoints"
    assert np.all(np.abs(trajectory.velocities_rad_s) <= robot.velocity_limits_rad_s + 1e-9)
    assert np.all(np.abs(trajectory.accelerations_rad_s2) <= robot.acceleration_limits_rad_s2 + 1e-9)
    # every sample lies on one of the straight edges
    for q in trajectory.positions_rad:
        distances = []
        for a, b in itertools.pairwise(waypoints):
            t = np.clip(np.dot(q - a, b - a) / np.dot(b - a, b - a), 0, 1)
            distances.append(np.linalg.norm(a + t * (b - a) - q))
        assert min(distances) < 1e-9
    smooth = time_parameterize(open_scene, waypoints, VALIDATION)
    assert smooth.method == "toppra-spline" and smooth.duration_s <= trajectory.duration_s + 1e-6


def _on_the_edges(positions, waypoints):
    """Whether every row of ``positions`` lies on one of the straight edges between ``waypoints``."""
    for q in positions:
        distances = []
        for a, b in itertools.pairwise(waypoints):
            t = np.clip(np.dot(q - a, b - a) / np.dot(b - a, b - a), 0, 1)
            distances.append(np.linalg.norm(a + t * (b - a) - q))
        if min(distances) > 1e-9:
            return False
    return True


@pytest.mark.parametrize("wanted_s", [2.5, 3.2])
def test_a_slow_approach_lasts_as_asked_along_the_same_edges_within_limits(open_scene, wanted_s):
    robot = open_scene.robot
    waypoints = np.array([[0.0, 0.0], [1.0, 0.5], [1.5, -0.5]])
    plain = _stop_at_waypoints(open_scene, waypoints, VALIDATION)
    slow = _stop_at_waypoints(open_scene, waypoints, VALIDATION, approach=SlowApproach(0.3, wanted_s))
    t, q, v = slow.times_s, slow.positions_rad, slow.velocities_rad_s
    assert plain.duration_s < wanted_s
    assert abs(slow.duration_s - wanted_s) < 1e-6  # reachable above the speed floor: exactly as long as asked
    assert _on_the_edges(q, waypoints)
    np.testing.assert_array_equal(q[[0, -1]], waypoints[[0, -1]])
    np.testing.assert_array_equal(v[[0, -1]], 0.0)
    assert np.all(np.diff(t) > 0) and np.diff(t).max() <= APPROACH_SAMPLE_S + 1e-9
    assert np.all(np.abs(v) <= robot.velocity_limits_rad_s + 1e-9)
    assert np.all(np.abs(slow.accelerations_rad_s2) <= robot.acceleration_limits_rad_s2 + 1e-9)
    # the first edge is timed as before (rest at the middle waypoint); only the last one changed
    corner = int(np.argmin(np.linalg.norm(q - waypoints[1], axis=1)))
    np.testing.assert_array_equal(v[corner], 0.0)
    np.testing.assert_allclose(t[corner], plain.times_s[np.argmin(np.linalg.norm(plain.positions_rad - waypoints[1],
                                                                                  axis=1))])
    # the last 30 % of the last edge at one low speed: no joint faster there than at any time before its braking
    last = waypoints[2] - waypoints[1]
    along = (q - waypoints[1]) @ last / (last @ last)
    tail = (t > t[corner]) & (along > 0.7 + 1e-6) & (along < 0.95)
    speed = np.abs(v @ last) / np.linalg.norm(last)
    assert tail.sum() >= 5 and np.ptp(speed[tail]) < 1e-9 and speed[tail].max() < 0.5 * speed.max()
    # positions follow the velocities (trapezoidal integration, exact within each constant-acceleration phase)
    assert np.abs(np.diff(q, axis=0) - 0.5 * (v[1:] + v[:-1]) * np.diff(t)[:, None]).max() < 1e-3


def test_a_slow_approach_changes_nothing_where_the_motion_already_lasts_and_stops_at_its_speed_floor(open_scene):
    waypoints = np.array([[0.0, 0.0], [1.2, -0.4]])
    plain = _stop_at_waypoints(open_scene, waypoints, VALIDATION)
    same = _stop_at_waypoints(open_scene, waypoints, VALIDATION, approach=SlowApproach(0.3, plain.duration_s))
    np.testing.assert_array_equal(same.times_s, plain.times_s)
    np.testing.assert_array_equal(same.positions_rad, plain.positions_rad)
    floor = _stop_at_waypoints(open_scene, waypoints, VALIDATION, approach=SlowApproach(0.3, 1e3, min_speed=0.1))
    assert plain.duration_s < floor.duration_s < 1e3  # held at a tenth of the edge's top speed, not slower
    via = time_parameterize(open_scene, waypoints, VALIDATION, smooth=False, approach=SlowApproach(0.3, 2.0))
    assert via.method == "stop-at-waypoints" and abs(via.duration_s - 2.0) < 1e-6
    for share, speed in ((0.0, 0.1), (1.0, 0.1), (0.3, 0.0), (0.3, 1.5)):
        with pytest.raises(InvalidTrajectoryOptionsError, match="slow approach"):
            SlowApproach(share, 2.0, speed)


def test_descent_reports_why_it_stopped(walled_scene, open_scene):
    greedy = Descent(open_scene, JointDistanceCost(open_scene.robot.continuous_joints), DescentOptions())
    outcome = greedy.run(np.array([0.0, 0.0]), np.array([1.0, 1.0]), deadline=float("inf"))
    assert outcome.reached and outcome.reason == "reached" and len(outcome.waypoints) >= 2
    blocked = Descent(walled_scene, JointDistanceCost(walled_scene.robot.continuous_joints),
                      DescentOptions(max_steps=30))
    outcome = blocked.run(np.array([0.0, 0.0]), np.array([np.pi - 1e-3, 0.0]), deadline=float("inf"))
    assert not outcome.reached and outcome.reason in ("stall", "blocked", "max_steps")
    late = blocked.run(np.array([0.0, 0.0]), np.array([np.pi - 1e-3, 0.0]), deadline=0.0)
    assert late.reason == "deadline" and len(late.waypoints) == 1


def test_learned_cost_gradient_points_downhill(walled_scene):
    cost = LearnedCost(walled_scene.runtime, walled_scene.weights)
    q, g = np.array([[0.3, -0.4]]), np.array([1.0, 0.8])
    value, gradient = cost.cost_and_gradient(q, g)
    stepped = cost.cost(q - 1e-3 * gradient / np.linalg.norm(gradient), g)
    assert stepped[0] < value[0]


def test_validation_finds_the_first_colliding_edge_and_honours_the_deadline(walled_scene):
    """Discs at (0, ±0.25): θ1 = ±π/2 with the arm stretched collides; edges before it are free."""
    path = np.array([[2.0, 0.0], [2.5, 0.0], [2.0, 0.5], [1.0, 0.0], [2.0, 0.0]])
    expected = next((k for k in range(len(path) - 1)
                     if check_motions_validated(walled_scene.exact, path[k:k + 1], path[k + 1:k + 2], VALIDATION)[0]),
                    None)
    assert expected == 2, "the third edge ends at θ1 = 1.0, inside the upper disc's shadow"
    assert first_invalid_edge(walled_scene, path, VALIDATION) == expected
    assert first_invalid_edge(walled_scene, path[:3], VALIDATION) is None
    assert first_invalid_edge(walled_scene, path[:1], VALIDATION) is None
    with pytest.raises(ValidationDeadline):
        first_invalid_edge(walled_scene, path, VALIDATION, deadline=0.0)


def test_validation_skips_certified_edges_and_reports_offsets_from_the_path_start(walled_scene):
    """Edges flagged certified are not checked again (an edge that collides but is flagged is taken as the caller
    says, which shows it was skipped); the index and the certified-prefix reports count from the whole path."""
    path = np.array([[2.0, 0.0], [2.5, 0.0], [2.0, 0.5], [1.0, 0.0], [2.0, 0.0]])  # edges 2, 3 collide
    reports: list[int] = []
    assert first_invalid_edge(walled_scene, path, VALIDATION, on_certified=reports.append,
                              certified=np.array([True, True, False, False])) == 2
    assert reports == sorted(reports) and reports[0] == 2  # edges 0, 1 certified without a check
    before = walled_scene.check_counts()["fast"]
    reports.clear()
    assert first_invalid_edge(walled_scene, path, VALIDATION, on_certified=reports.append,
                              certified=np.ones(4, dtype=bool)) is None
    assert walled_scene.check_counts()["fast"] == before and reports == [4]
    assert first_invalid_edge(walled_scene, path, VALIDATION, certified=np.array([False, True, True, True])) is None
    assert first_invalid_edge(walled_scene, path, VALIDATION, certified=np.array([False, True, True, False])) == 3
    assert first_invalid_edge(walled_scene, path, VALIDATION, certified=np.array([False, False, False, True])) == 2
    with pytest.raises(ValueError, match="one flag per edge"):
        first_invalid_edge(walled_scene, path, VALIDATION, certified=np.ones(3, dtype=bool))


@pytest.mark.parametrize("name", ["arm3", "gen3"])
def test_validation_answers_as_fcl_alone_and_fcl_sees_only_the_flagged_configurations(name):
    from service.planner import PlanningScene
    from service.robots import load_robot
    from service.scenes import random_workspace

    robot = load_robot(name)
    rng = np.random.default_rng(8)
    outcomes = set()
    for seed in range(4):
        scene = PlanningScene.build(robot, random_workspace(name, seed), roadmap=False)
        for _ in range(6):
            path = robot.sample_configurations(rng, 1) + np.cumsum(rng.normal(0.0, 0.15, (6, robot.dof)), axis=0)
            path = np.clip(path, robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1])
            alone = next((k for k in range(len(path) - 1) if check_motions_validated(
                scene.exact, path[k:k + 1], path[k + 1:k + 2], VALIDATION)[0]), None)
            before = scene.check_counts()
            assert first_invalid_edge(scene, path, VALIDATION) == alone
            after = scene.check_counts()
            assert after["fcl"] - before["fcl"] <= after["fast"] - before["fast"]
            outcomes.add(alone is None)
    assert outcomes == {True, False}  # free and colliding paths both met: the comparison means something


def test_a_path_of_edges_within_the_resolution_has_each_waypoint_checked_once_and_answers_as_fcl_alone():
    """A trajectory's samples (no edge longer than the resolution): nothing between waypoints to check, so the fast
    checker sees each waypoint once, and the answer is FCL's alone."""
    from service.planner import PlanningScene
    from service.robots import load_robot
    from service.scenes import random_workspace

    robot = load_robot("gen3")
    rng = np.random.default_rng(5)
    outcomes = set()
    for seed in range(3):
        scene = PlanningScene.build(robot, random_workspace("gen3", seed), roadmap=False)
        for _ in range(4):
            path = robot.sample_configurations(rng, 1) + np.cumsum(rng.normal(0.0, 0.001, (400, robot.dof)), axis=0)
            path = np.clip(path, robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1])
            assert motion_step_counts(robot, path[:-1], path[1:], VALIDATION).max() == 1
            alone = next((k for k in range(len(path) - 1) if check_motions_validated(
                scene.exact, path[k:k + 1], path[k + 1:k + 2], VALIDATION)[0]), None)
            before = scene.check_counts()["fast"]
            assert first_invalid_edge(scene, path, VALIDATION) == alone
            if alone is None:
                assert scene.check_counts()["fast"] - before == len(path)
            outcomes.add(alone is None)
    assert outcomes == {True, False}


@pytest.mark.parametrize("name", ["arm3", "gen3"])
def test_one_motion_is_free_exactly_when_its_edge_validates(name):
    """``motion_free`` (one compiled call per flagged configuration) answers as ``first_invalid_edge`` on the
    two-waypoint path, FCL asked only where the fast checker flags a configuration."""
    from service.planner import PlanningScene
    from service.planner.validation import motion_free
    from service.robots import load_robot
    from service.scenes import random_workspace

    robot = load_robot(name)
    rng = np.random.default_rng(4)
    outcomes = []
    for seed in range(3):
        scene = PlanningScene.build(robot, random_workspace(name, seed), roadmap=False)
        starts = robot.sample_configurations(rng, 60)
        starts = starts[~scene.fast.check_validated(starts)][:25]
        for q_from in starts:
            q_to = np.clip(q_from + rng.normal(0.0, 0.5, robot.dof), robot.joint_limits_rad[:, 0],
                           robot.joint_limits_rad[:, 1])
            expected = first_invalid_edge(scene, np.stack([q_from, q_to]), VALIDATION) is None
            before = scene.check_counts()
            assert motion_free(scene, q_from, q_to, VALIDATION) == expected
            after = scene.check_counts()
            assert after["fcl"] - before["fcl"] <= max(after["fast"] - before["fast"], 1)
            outcomes.append(expected)
    assert 0 < sum(outcomes) < len(outcomes)


def test_rrtconnect_grows_from_whichever_start_root_reaches_the_goal(walled_scene):
    """Roots on both sides of the discs: only the east one (θ1 = 0.3) reaches an east goal; the path begins there."""
    west, east, goal = np.array([2.0, 0.0]), np.array([0.3, 0.0]), np.array([-0.5, 0.3])
    found = SamplingPlanner(walled_scene, "rrtconnect").solve_from_any(np.stack([west, east]), goal, 5.0)
    assert found is not None
    root, path = found
    assert root == 1
    np.testing.assert_array_equal(path[0], east)
    assert not check_motions_validated(walled_scene.exact, path[:-1], path[1:], VALIDATION).any()


def test_a_repair_keeps_the_prefix_up_to_the_root_it_grew_from(walled_scene):
    """A prefix ending in the wrong component: unreported, the repair grows from its start and drops the rest;
    reported (a stream may have sent it), it must continue from the end, which leads nowhere."""
    import time

    from service.planner import Planner, PlanOptions
    from service.planner.planner import _Call

    planner = Planner(walled_scene, PlanOptions(timeout_ms=600))
    prefix, goal = np.array([[0.3, 0.0], [2.0, 0.0]]), np.array([-0.5, 0.3])
    attempt = planner._repair_from(prefix, ["c2g"], goal, "descent stopped (stall)", time.perf_counter() + 0.6,
                                   _Call(), report=False)
    assert attempt.waypoints is not None, attempt.message
    np.testing.assert_array_equal(attempt.waypoints[0], prefix[0])
    assert set(attempt.segment_planners) == {"rrtconnect"} and "grew from descent waypoint 0 of 1" in attempt.message
    reported = planner._repair_from(prefix, ["c2g"], goal, "descent stopped (stall)", time.perf_counter() + 0.3,
                                    _Call(), report=True)
    assert reported.waypoints is None and reported.status.value == "no_path"
    assert reported.failed_stage is Stage.REPAIR


def test_stage_timings_keep_the_stages_present_in_field_order():
    timings = StageTimings.planner()
    assert timings.as_dict() == dict.fromkeys(("descent", "validate", "repair", "smooth", "time_parameterize"), 0.0)
    timings.add(Stage.DESCENT, 1.25)
    timings.add(Stage.IK, 2.0)
    with timings.timed(Stage.REPAIR):
        pass
    assert timings.descent == 1.25 and timings.ik == 2.0 and timings.repair > 0 and timings.total is None
    assert list(timings.as_dict())[:2] == ["ik", "descent"]
    merged = StageTimings(descent=1.0, first_chunk=3.0).merged(StageTimings(descent=0.5, total=9.0))
    assert merged.as_dict() == {"descent": 1.5, "first_chunk": 3.0, "total": 9.0}
    assert StageTimings(smooth=1.23456).rounded(2).smooth == 1.23
    assert {f.name for f in fields(StageTimings)} >= {stage.value for stage in Stage} - {"screen"}


def test_a_failed_plan_names_its_stage_and_has_no_path():
    result = failed_plan(PlanStatus.TIMEOUT, Stage.COPY_WAIT, 7, "no copy in time")
    assert (result.status, result.planner, result.failed_stage) == (PlanStatus.TIMEOUT, PlannerName.NONE,
                                                                    Stage.COPY_WAIT)
    assert result.waypoints.shape == (0, 7) and not result.success and result.timings_ms.as_dict() == {}
    with pytest.raises(ValueError, match="failure status"):
        failed_plan(PlanStatus.SUCCESS, Stage.DESCENT, 7, "")


def test_shortcut_options_check_their_range():
    with pytest.raises(InvalidPlanOptionsError, match="rounds must be >= 0"):
        ShortcutOptions(rounds=-1)


def test_repair_options_check_their_range_and_spread_the_roots():
    with pytest.raises(InvalidPlanOptionsError, match="must be >= 1"):
        RepairOptions(attempts=0)
    with pytest.raises(InvalidPlanOptionsError, match="must be >= 0"):
        RepairOptions(finish_reserve_s=-1.0)
    np.testing.assert_array_equal(RepairOptions(roots=3).root_indices(11), [0, 5, 10])
    np.testing.assert_array_equal(RepairOptions().root_indices(2), [0, 1])


def test_points_at_interpolates_inside_edges_from_start_to_end():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    cumulative = np.array([0.0, 1.0, 3.0])
    edges, points = _points_at(path, cumulative, np.array([0.0, 0.5, 1.0, 2.0, 3.0]))
    assert edges.tolist() == [0, 0, 1, 1, 1]  # the end lies on the last edge
    assert np.allclose(points, [[0, 0], [0.5, 0], [1, 0], [1, 1], [1, 2]])
