"""plan(): invariants on the shipped planar2 model and real scenes, statuses, deadlines, goal sets, bad input."""

import time

import numpy as np
import pytest

from service.errors import InvalidConfigurationError
from service.planner import InvalidPlanOptionsError, Planner, PlannerName, PlanOptions, PlanStatus, plan
from service.planner.options import DescentOptions, ShortcutOptions
from service.planner.stages import Stage
from service.robots import load_robot
from service.scenes import random_workspace
from service.workspace import Box, Workspace
from tests.service.planner.conftest import assert_valid_path, far_apart_queries

START_EAST = np.array([0.0, 0.0])  # link 1 along +x: on one side of the walled discs
GOAL_WEST = np.array([np.pi - 1e-3, 0.0])  # along -x: the other side


def test_paths_are_valid_and_smoothing_never_lengthens(planar2_scenes):
    rng = np.random.default_rng(3)
    planners = {"plain": [], "smooth": []}
    for scene in planar2_scenes:
        smooth, plain = Planner(scene, PlanOptions()), Planner(scene, PlanOptions(smooth=False))
        for start, goal in far_apart_queries(scene, 4, rng):
            a, b = smooth.plan(start, goal), plain.plan(start, goal)
            if a.success:
                assert_valid_path(scene, a, start, goal)
                assert a.length_rad <= a.unsmoothed_length_rad + 1e-9
            if b.success:
                assert_valid_path(scene, b, start, goal)
                assert b.length_rad == pytest.approx(b.unsmoothed_length_rad)
            if a.success and b.success and a.descent_reached_goal and b.descent_reached_goal:
                assert a.length_rad <= b.length_rad + 1e-9  # the same deterministic descent, then smoothed
                assert a.predicted_cost_rad is not None and a.predicted_cost_rad > 0
                assert a.goal_index == 0 and a.planner in (PlannerName.C2G, PlannerName.C2G_RRTCONNECT)
                assert set(a.timings_ms.as_dict()) >= {"descent", "validate", "repair", "smooth", "total"}
                # FCL sees only what the fast checker flags (often nothing): never more than the fast checker saw
                assert a.collision_checks["fast"] > 0 and 0 <= a.collision_checks["fcl"] <= a.collision_checks["fast"]
            planners["smooth"].append(a)
    assert all(r.success for r in planners["smooth"])  # every query is solvable (one grid component)


def test_descent_alone_reaches_most_goals_and_labels_its_segments(planar2_scenes):
    rng = np.random.default_rng(4)
    reached = 0
    for scene in planar2_scenes:
        planner = Planner(scene, PlanOptions(fallback=False, smooth=False))
        for start, goal in far_apart_queries(scene, 4, rng):
            result = planner.plan(start, goal)
            if result.success:
                reached += 1
                assert result.planner is PlannerName.C2G and result.descent_reached_goal
                assert result.failed_stage is None
                assert set(result.segment_planners) == {"c2g"}
                assert result.descent_stops == ("goal",)
            else:
                assert result.status is PlanStatus.NO_PATH and result.waypoints.shape == (0, 2)
                assert "fallback is off" in result.message and result.failed_stage is Stage.DESCENT
                (stop,) = result.descent_stops  # the reason the message names
                assert stop in ("stall", "blocked", "max_steps") and f"descent stopped ({stop})" in result.message
    assert reached >= 6, reached


def test_start_and_goal_in_collision_are_statuses(walled_scene):
    planner = Planner(walled_scene)
    inside = np.array([np.pi / 2, 0.0])  # link 1 through the disc at (0, 0.25)
    result = planner.plan(inside, START_EAST)
    assert result.status is PlanStatus.START_IN_COLLISION and result.planner is PlannerName.NONE
    assert result.waypoints.shape == (0, 2) and result.failed_stage is Stage.SCREEN
    goal_hits = planner.plan(START_EAST, inside)
    assert goal_hits.status is PlanStatus.GOAL_IN_COLLISION and goal_hits.failed_stage is Stage.SCREEN
    assert planner.plan(START_EAST, goals=[inside, inside]).status is PlanStatus.GOAL_IN_COLLISION


@pytest.mark.parametrize("fallback", [True, False])
def test_a_walled_off_goal_is_no_path_within_the_deadline(walled_scene, fallback):
    planner = Planner(walled_scene, PlanOptions(timeout_ms=300, fallback=fallback))
    began = time.perf_counter()
    result = planner.plan(START_EAST, GOAL_WEST)
    elapsed_ms = (time.perf_counter() - began) * 1e3
    # with the fallback, RRT-Connect searched to the deadline: no_path; without, the descent may still be
    # wandering at the deadline (timeout) or have given up (no_path)
    expected = {PlanStatus.NO_PATH} if fallback else {PlanStatus.NO_PATH, PlanStatus.TIMEOUT}
    assert result.status in expected, result.message
    assert result.waypoints.shape == (0, 2) and result.planner is PlannerName.NONE
    assert result.failed_stage in ({Stage.REPAIR} if fallback else {Stage.DESCENT, Stage.VALIDATE}), result.message
    assert elapsed_ms <= 300 + 150, elapsed_ms
    assert result.timings_ms.total == pytest.approx(elapsed_ms, abs=5)


def test_the_deadline_is_honoured_on_a_hard_7_dof_query():
    robot = load_robot("gen3")
    workspace = random_workspace("gen3", 910010)
    from service.planner import PlanningScene

    scene = PlanningScene.build(robot, workspace)
    rng = np.random.default_rng(0)
    (start, goal), = far_apart_queries(scene, 1, rng, min_l1_rad=2 * np.pi)
    for timeout in (20.0, 80.0):
        began = time.perf_counter()
        result = Planner(scene, PlanOptions(timeout_ms=timeout)).plan(start, goal)
        elapsed_ms = (time.perf_counter() - began) * 1e3
        assert result.status in (PlanStatus.SUCCESS, PlanStatus.TIMEOUT, PlanStatus.NO_PATH)
        # the deadline bounds the search; a found path is still validated and smoothed (bounded work)
        assert elapsed_ms <= timeout + 250, (timeout, elapsed_ms, result.timings_ms)
        if result.success:
            assert_valid_path(scene, result, start, goal)


def test_goal_sets_skip_unreachable_and_colliding_goals(walled_scene):
    inside = np.array([np.pi / 2, 0.0])
    reachable = np.array([0.8, -0.5])
    planner = Planner(walled_scene, PlanOptions(timeout_ms=400))
    result = planner.plan(START_EAST, goals=[inside, GOAL_WEST, reachable])
    assert result.success and result.goal_index == 2, result.message
    assert_valid_path(walled_scene, result, START_EAST, reachable)


def test_goal_sets_pick_the_lowest_predicted_cost_first(planar2_scenes):
    from benchmarks import queries

    scene = planar2_scenes[0]
    grid = queries.build_grid(scene)
    pairs = queries.far_apart_queries(scene, 8, np.random.default_rng(5), grid)
    start = pairs[0][0]
    component = grid.components[grid.nearest_free_cell(start)]
    goals = [g for _, g in pairs if grid.components[grid.nearest_free_cell(g)] == component][:3]
    assert len(goals) >= 2
    costs = scene.runtime.cost(scene.weights, np.repeat(start[None], len(goals), axis=0), np.stack(goals))
    result = Planner(scene).plan(start, goals=goals)
    assert result.success and result.goal_index == int(np.argmin(costs))
    assert result.predicted_cost_rad == pytest.approx(float(costs.min()), rel=1e-5)
    assert_valid_path(scene, result, start, goals[result.goal_index])


def test_without_a_model_rrtconnect_plans_alone(planar2_scenes):
    from service.planner import PlanningScene

    scene = planar2_scenes[1]
    no_model = PlanningScene(scene.robot, scene.workspace, scene.fast, scene.exact, None, None)
    rng = np.random.default_rng(6)
    for start, goal in far_apart_queries(no_model, 3, rng):
        for planner in (Planner(no_model), Planner(scene, PlanOptions(use_model=False))):
            result = planner.plan(start, goal)
            if result.success:
                assert result.planner is PlannerName.RRTCONNECT and not result.descent_reached_goal
                assert set(result.segment_planners) == {"rrtconnect"} and result.descent_stops == ()
                assert result.predicted_cost_rad is None
                assert_valid_path(no_model, result, start, goal)


def test_greedy_control_uses_the_same_machinery(planar2_scenes):
    scene = planar2_scenes[2]
    (start, goal), = far_apart_queries(scene, 1, np.random.default_rng(7))
    result = Planner(scene, PlanOptions(fallback=False), greedy=True).plan(start, goal)
    assert result.planner in (PlannerName.GREEDY, PlannerName.NONE)
    if result.success:
        assert set(result.segment_planners) == {"greedy"}
        assert_valid_path(scene, result, start, goal)


def test_time_parameterisation_respects_the_limits(planar2_scenes):
    scene = planar2_scenes[0]
    robot = scene.robot
    planner = Planner(scene, PlanOptions(time_parameterize=True))
    checked = 0
    for start, goal in far_apart_queries(scene, 4, np.random.default_rng(8)):
        result = planner.plan(start, goal)
        if not result.success:
            continue
        checked += 1
        trajectory = result.trajectory
        assert trajectory is not None and trajectory.method in ("toppra-spline", "stop-at-waypoints")
        assert np.all(np.diff(trajectory.times_s) > 0) and trajectory.times_s[0] == 0
        np.testing.assert_allclose(trajectory.positions_rad[0], result.waypoints[0])
        np.testing.assert_allclose(trajectory.positions_rad[-1], result.waypoints[-1])
        assert np.all(np.abs(trajectory.velocities_rad_s) <= robot.velocity_limits_rad_s * 1.01 + 1e-9)
        assert np.all(np.abs(trajectory.accelerations_rad_s2) <= robot.acceleration_limits_rad_s2 * 1.01 + 1e-9)
        np.testing.assert_allclose(trajectory.velocities_rad_s[[0, -1]], 0.0)
        assert result.timings_ms.time_parameterize is not None
    assert checked >= 2


def test_one_shot_plan_builds_the_scene_and_reports_encode(planar2_runtime):
    robot = load_robot("planar2")
    result = plan(robot, random_workspace("planar2", 910004), START_EAST, np.array([1.0, 1.0]),
                  runtime=planar2_runtime)
    assert result.timings_ms.encode > 0 and result.timings_ms.total >= result.timings_ms.encode


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"start": [0.0], "goal": [0.0, 0.0]}, "start"),
    ({"start": [0.0, 0.0], "goal": [0.0, 0.0, 0.0]}, "goal"),
    ({"start": [0.0, 0.0], "goal": [0.0, 4.0]}, "goal"),
    ({"start": [0.0, 0.0]}, "exactly one of goal"),
    ({"start": [0.0, 0.0], "goal": [0.0, 0.0], "goals": [[0.0, 0.0]]}, "exactly one of goal"),
    ({"start": [0.0, 0.0], "goals": np.zeros((0, 2))}, "goals"),
    ({"start": [0.0, float("nan")], "goal": [0.0, 0.0]}, "start"),
])
def test_bad_configurations_are_domain_errors(walled_scene, kwargs, message):
    with pytest.raises(InvalidConfigurationError, match=message):
        Planner(walled_scene).plan(**kwargs)


def test_limits_within_tolerance_are_clamped(walled_scene):
    result = Planner(walled_scene).plan([0.0, 0.0], [0.0, np.pi + 5e-7])
    assert result.success and np.all(np.abs(result.waypoints) <= np.pi + 1e-12)


@pytest.mark.parametrize("options", [
    lambda: PlanOptions(timeout_ms=0), lambda: PlanOptions(timeout_ms=-5), lambda: ShortcutOptions(rounds=-1),
    lambda: DescentOptions(step_rad=0), lambda: DescentOptions(step_rad=2.0),
    lambda: DescentOptions(candidates=0), lambda: DescentOptions(max_steps=0),
])
def test_bad_options_are_refused_with_a_message(options):
    """Each stage's options check their own ranges when built."""
    with pytest.raises(InvalidPlanOptionsError, match="must be"):
        options()


def test_a_gen3_query_whose_straight_motion_collides_is_solved_without_a_model():
    """No gen3 model is needed: without one, the shipped roadmap (when ready in time) or RRT-Connect plans around
    the wall, RRT-Connect alone without the roadmap, and the path is FCL-valid."""
    from service.collision.motion import check_motions_validated
    from service.planner import PlanningScene

    robot = load_robot("gen3")
    wall = Workspace.from_primitives([Box((0.5, 0.0, 0.3), (0.1, 1.2, 0.6)), Box((0.0, 0.55, 0.9), (0.6, 0.1, 0.4))])
    with pytest.MonkeyPatch.context() as patch:  # the suite turns the roadmap repair off (tests/conftest.py)
        patch.setenv("C2G_ROADMAP_REPAIR", "1")
        scene = PlanningScene.build(robot, wall)
    assert scene.roadmap is not None
    rng = np.random.default_rng(11)
    start = np.zeros(7)
    while True:
        goal = robot.sample_configurations(rng, 1)[0]
        if not scene.exact.check(goal[None])[0] and check_motions_validated(scene.exact, start[None], goal[None])[0]:
            break
    result = Planner(scene, PlanOptions(timeout_ms=5000)).plan(start, goal)
    assert result.success and result.planner in (PlannerName.ROADMAP, PlannerName.RRTCONNECT), result.message
    assert_valid_path(scene, result, start, goal)
    without = PlanningScene.build(robot, wall, roadmap=False)
    result = Planner(without, PlanOptions(timeout_ms=5000)).plan(start, goal)
    assert result.success and result.planner is PlannerName.RRTCONNECT, result.message
    assert_valid_path(without, result, start, goal)


def test_goal_screening_honours_the_deadline(walled_scene):
    """Goals are FCL-screened one at a time within the deadline, not all up front: a huge colliding goal set with a
    short deadline ends in TIMEOUT having checked only some of them."""
    inside = np.array([np.pi / 2, 0.0])  # collides (link 1 through the disc at (0, 0.25))
    goals = np.repeat(inside[None], 20_000, axis=0)
    before = walled_scene.exact.checks
    result = Planner(walled_scene, PlanOptions(timeout_ms=5)).plan(START_EAST, goals=goals)
    screened = walled_scene.exact.checks - before
    assert result.status is PlanStatus.TIMEOUT, result.message
    assert screened < len(goals), "every goal was screened although the deadline had passed"
    assert "deadline passed before a collision-free goal was found" in result.message
    assert result.failed_stage is Stage.SCREEN


def test_goal_sets_screen_lazily_and_still_report_all_colliding(walled_scene):
    inside = np.array([np.pi / 2, 0.0])
    reachable = np.array([0.8, -0.5])
    result = Planner(walled_scene, PlanOptions(timeout_ms=400)).plan(START_EAST, goals=[inside] * 50 + [reachable])
    assert result.success and result.goal_index == 50, result.message
    everything_collides = Planner(walled_scene).plan(START_EAST, goals=[inside] * 3)
    assert everything_collides.status is PlanStatus.GOAL_IN_COLLISION
    assert everything_collides.message == "all 3 goals collide (FCL)"


def test_a_path_ends_exactly_on_its_goal_or_a_lift_of_it(planar2_scenes):
    """The stages' interpolation and wrapping leave the end 1e-16 rad off; the result's last row is the goal
    itself (or goal + 2πk on continuous joints), so a caller may compare with ==."""
    from service.planner.cost_functions import goal_lift

    rng = np.random.default_rng(12)
    ended = 0
    for scene in planar2_scenes:
        continuous = scene.robot.continuous_joints
        for start, goal in far_apart_queries(scene, 3, rng):
            goals = np.stack([goal, scene.robot.sample_configurations(rng, 1)[0]])
            for result in (Planner(scene).plan(start, goal), Planner(scene).plan(start, goals=goals)):
                if result.success:
                    target = goal if result.goal_index in (None, 0) else goals[result.goal_index]
                    lift = goal_lift(result.waypoints[-1], target, continuous)
                    assert np.array_equal(result.waypoints[-1], lift)
                    assert np.allclose(np.mod(lift - target + 1e-9, 2 * np.pi), 1e-9)
                    ended += 1
    assert ended >= 6


def test_goal_lift_turns_only_continuous_joints_and_keeps_the_goal_when_no_turn_is_needed():
    from service.planner.cost_functions import goal_lift

    continuous = np.array([True, False])
    goal = np.array([-2.0, 1.0])
    assert np.array_equal(goal_lift(np.array([-1.9999999999999998, 0.9999999999999999]), goal, continuous), goal)
    assert np.array_equal(goal_lift(np.array([-2.0 + 2 * np.pi, 1.0]), goal, continuous), [-2.0 + 2 * np.pi, 1.0])
    assert np.array_equal(goal_lift(np.array([4.0, 7.0]), goal, continuous)[1:], [1.0])  # bounded: never turned
