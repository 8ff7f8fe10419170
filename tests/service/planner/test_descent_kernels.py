"""The compiled rollout and the compiled descent loop take the numpy reference's steps (float32 tolerance of the
model); the candidates' costs are the cost rows' costs."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from service.collision.motion import MotionResolution, check_motions_validated
from service.model.rbf_kernels import cost_rows_into, row_scratch, rows_scratch
from service.model.runtime import C2GRuntime
from service.planner import PlanningScene, descent_kernels
from service.planner.cost_functions import JointDistanceCost, LearnedCost, wrapped_difference
from service.planner.descent import ROLLOUT_STEPS, Descent
from service.planner.options import DescentOptions
from service.robots import load_robot
from service.scenes import random_workspace
from tests.service.planner.conftest import MODEL_STORE


@pytest.mark.parametrize("name", ["planar2", "gen3"])
def test_the_candidates_costs_are_the_cost_rows_costs_for_both_costs(name: str) -> None:
    """The candidates' scores: the learned costs evaluated together (``cost_rows_into``) equal ``_cost_row``'s within
    float32 rounding, the greedy joint distance (``_joint_distance``) exactly (continuous joints wrapped, q beyond
    ±π)."""
    robot = load_robot(name)
    runtime = C2GRuntime.load(MODEL_STORE / name)
    scene = PlanningScene.build(robot, random_workspace(name, 920004), runtime, roadmap=False)
    rng = np.random.default_rng(23)
    limits, continuous = robot.joint_limits_rad, np.asarray(robot.continuous_joints, dtype=bool)
    for learned in (True, False):
        descent = Descent(scene, LearnedCost(runtime, scene.weights) if learned
                          else JointDistanceCost(continuous), DescentOptions())
        for _ in range(3):
            goal = rng.uniform(limits[:, 0], limits[:, 1])
            terms = descent.cost.compiled_terms(goal) if learned else descent._dummy_terms()
            scratch, gradient = row_scratch(terms), np.empty(robot.dof)
            q = rng.uniform(limits[:, 0], limits[:, 1], (40, robot.dof)) + 2 * np.pi * continuous
            expected = np.array([descent_kernels._cost_row(row, goal, continuous, learned, terms, gradient, scratch)
                                 for row in q])
            if learned:
                together = np.empty(len(q))
                cost_rows_into(q, len(q), terms, rows_scratch(terms, len(q)), together)
                np.testing.assert_allclose(together, expected, rtol=1e-5, atol=1e-6)
            else:
                assert [descent_kernels._joint_distance(row, goal, continuous) for row in q] == list(expected)


def test_compiled_rollout_equals_the_reference(planar2_scenes) -> None:
    rng = np.random.default_rng(2)
    compared = steps = 0
    for scene in planar2_scenes:
        cost = LearnedCost(scene.runtime, scene.weights)
        descent = Descent(scene, cost, DescentOptions())
        limits = scene.robot.joint_limits_rad
        for _ in range(20):
            q, goal = rng.uniform(limits[:, 0], limits[:, 1], (2, scene.robot.dof))
            best = float(cost.cost(q[None], goal)[0])
            points, costs = descent._rollout(q, goal, best)
            ref_points, ref_costs = descent._rollout_reference(q, goal, best)
            same = min(len(points), len(ref_points))  # a near-tie on the progress test may end one a step early
            assert abs(len(points) - len(ref_points)) <= 1 and len(points) <= ROLLOUT_STEPS
            assert np.allclose(points[:same], ref_points[:same], atol=1e-5)
            assert np.allclose(costs[:same], ref_costs[:same], rtol=1e-5, atol=1e-6)
            assert (np.diff(np.r_[best, costs]) < 0).all()
            compared += len(points) == len(ref_points)
            steps += same
    assert compared >= 55 and steps > 100


@pytest.mark.parametrize("name", ["planar2", "arm3", "gen3"])
def test_compiled_descent_takes_the_reference_loops_steps(name: str) -> None:
    """``descent_kernels.descend`` against ``Descent.run_reference`` (same adaptive motion checks), with the learned
    model and the greedy joint distance, on random scenes: the same waypoints, stop reason and step count (the direct
    first try is off, so that every query runs the loop)."""
    robot = load_robot(name)
    runtime = C2GRuntime.load(MODEL_STORE / name)
    rng = np.random.default_rng(21)
    compared, mismatched, reasons = 0, 0, set()
    for seed in (920001, 920002):
        scene = PlanningScene.build(robot, random_workspace(name, seed), runtime, roadmap=False)
        for cost in (LearnedCost(runtime, scene.weights), JointDistanceCost(robot.continuous_joints)):
            descent = Descent(scene, cost, DescentOptions(direct_first=False), MotionResolution())
            assert descent.compiled
            samples = robot.sample_configurations(rng, 200)
            free = samples[~scene.fast.check_validated(samples)]
            for start, goal in zip(free[0:12:2], free[1:12:2], strict=True):
                before = scene.fast.checks
                compiled = descent.run(start, goal, time.perf_counter() + 30.0)
                counted = scene.fast.checks - before
                reference = descent.run_reference(start, goal, time.perf_counter() + 30.0)
                compared += 1
                reasons.add(compiled.reason)
                assert counted > 0  # the kernel's evaluations are counted as the checker's
                same = (compiled.reason == reference.reason and compiled.steps == reference.steps
                        and compiled.waypoints.shape == reference.waypoints.shape
                        and np.allclose(compiled.waypoints, reference.waypoints, atol=1e-6))
                mismatched += not same  # a float32 near-tie between two candidates may pick the other one
                if compiled.reached:
                    np.testing.assert_array_equal(compiled.waypoints[0], start)
                    path = compiled.waypoints
                    assert not check_motions_validated(scene.fast, path[:-1], path[1:]).any()
    assert compared == 24 and mismatched <= compared // 10, (compared, mismatched)
    assert "reached" in reasons


@pytest.mark.parametrize("name", ["planar2", "gen3"])
def test_the_direct_first_try_takes_the_free_straight_motion_and_else_runs_the_loop(name: str) -> None:
    """With ``direct_first`` a query whose straight motion the fast checker certifies free is answered by that one
    edge (no step); any other query gets exactly the loop's answer."""
    robot = load_robot(name)
    runtime = C2GRuntime.load(MODEL_STORE / name)
    scene = PlanningScene.build(robot, random_workspace(name, 920003), runtime, roadmap=False)
    cost = LearnedCost(runtime, scene.weights)
    direct = Descent(scene, cost, DescentOptions(), MotionResolution())
    loop = Descent(scene, cost, DescentOptions(direct_first=False), MotionResolution())
    rng = np.random.default_rng(22)
    samples = robot.sample_configurations(rng, 300)
    free = samples[~scene.fast.check_validated(samples)]
    straight = 0
    for start, goal in zip(free[0:40:2], free[1:40:2], strict=True):
        answer = direct.run(start, goal, time.perf_counter() + 30.0)
        end = start + wrapped_difference(start, goal, robot.continuous_joints)
        if not check_motions_validated(scene.fast, start[None], end[None])[0]:
            straight += 1
            assert answer.reached and answer.steps == 0 and len(answer.waypoints) == 2
            np.testing.assert_array_equal(answer.waypoints[0], start)
            np.testing.assert_allclose(answer.waypoints[1], end, atol=1e-9)
        else:
            expected = loop.run(start, goal, time.perf_counter() + 30.0)
            assert answer.reason == expected.reason and answer.steps == expected.steps
            np.testing.assert_allclose(answer.waypoints, expected.waypoints)
    assert 0 < straight < 20  # both kinds of query occur


WARM_UP_THEN_LIST_SIGNATURES = """
from service.model.runtime import C2GRuntime
from service.planner import descent_kernels
from service.planner.descent import warm_up_descent
from service.robots import load_robot
warm_up_descent(load_robot("planar2"), C2GRuntime.load("model_store/planar2"))
print(len(descent_kernels.descend.signatures))
"""


def test_the_warm_up_runs_the_compiled_loop_although_its_query_is_open() -> None:
    """``warm_up_descent``'s query has a free straight motion, which the direct first try would settle: in a fresh
    interpreter the warm-up must still leave ``descend`` compiled (or loaded from numba's cache), so that the
    service's first plan does not pay for it."""
    done = subprocess.run([sys.executable, "-c", WARM_UP_THEN_LIST_SIGNATURES], cwd=MODEL_STORE.parent,
                          capture_output=True, text=True, timeout=600, check=True)
    assert int(done.stdout.split()[-1]) >= 1, done.stdout + done.stderr
