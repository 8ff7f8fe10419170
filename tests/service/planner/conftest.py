"""Shared scenes for planner tests: the shipped planar2 model on random and hand-built workspaces."""

from pathlib import Path

import numpy as np
import pytest

from benchmarks import queries
from service.collision.motion import MotionResolution, check_motions_validated
from service.collision.warm_up import warm_up_checker_kernels
from service.model.runtime import C2GRuntime
from service.planner import PlanningScene
from service.planner.cost_functions import wrapped_difference
from service.planner.descent import warm_up_descent
from service.planner.shortcut import warm_up_shortcut
from service.robots import load_robot
from service.scenes import random_workspace
from service.workspace import Circle, Workspace

MODEL_STORE = Path(__file__).resolve().parents[3] / "model_store"
VALIDATION = MotionResolution(adaptive=False)


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels(planar2_runtime) -> None:
    """Load the compiled kernels before the first test (as the service does at start-up), so that no test's first
    plan spends its deadline loading numba's cache."""
    robot = load_robot("planar2")
    warm_up_checker_kernels(robot)
    warm_up_descent(robot, planar2_runtime)
    warm_up_shortcut(robot)


@pytest.fixture(scope="session")
def planar2_runtime():
    return C2GRuntime.load(MODEL_STORE / "planar2")


@pytest.fixture(scope="session")
def planar2_scenes(planar2_runtime):
    robot = load_robot("planar2")
    return [PlanningScene.build(robot, random_workspace("planar2", seed), planar2_runtime)
            for seed in (910001, 910002, 910003)]


@pytest.fixture(scope="session")
def walled_scene(planar2_runtime):
    """Two discs at (0, ±0.25) m block link 1 from passing ±90°: θ1 = 0 and θ1 = π are in different components."""
    workspace = Workspace.from_primitives([Circle((0.0, 0.25), 0.06), Circle((0.0, -0.25), 0.06)])
    return PlanningScene.build(load_robot("planar2"), workspace, planar2_runtime)


def far_apart_queries(scene, count, rng, min_l1_rad=np.pi):
    """``count`` solvable (start, goal) pairs: FCL-free, ``min_l1_rad`` apart, one grid component (planar2)."""
    grid = queries.build_grid(scene) if scene.robot.name == "planar2" else None
    pairs = queries.far_apart_queries(scene, count, rng, grid, min_l1_rad)
    assert len(pairs) == count
    return pairs


def assert_valid_path(scene, result, start, goal):
    """Endpoints are start and goal (goal modulo 2π on continuous joints); every edge is FCL-free at 1 cm."""
    path = result.waypoints
    robot = scene.robot
    assert path.shape[0] >= 2 and path.shape[1] == robot.dof
    np.testing.assert_allclose(path[0], start, atol=1e-12)
    np.testing.assert_allclose(wrapped_difference(path[-1], goal, robot.continuous_joints), 0.0, atol=1e-9)
    bounded = ~np.asarray(robot.continuous_joints)
    np.testing.assert_allclose(path[-1][bounded], goal[bounded], atol=1e-12)
    colliding = check_motions_validated(scene.exact, path[:-1], path[1:], VALIDATION)
    assert not colliding.any(), f"edges {np.flatnonzero(colliding)} collide"
    assert len(result.segment_planners) == len(path) - 1
