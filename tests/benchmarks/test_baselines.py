"""The comparison planners return valid paths on a real scene: A* on the grid, PRM, RRT-smooth."""

import numpy as np
import pytest

from benchmarks import baselines, queries
from service.collision.motion import MotionResolution, check_motions_validated
from service.planner import PlanningScene
from service.planner.cost_functions import wrapped_difference
from service.robots import load_robot
from service.scenes import random_workspace


@pytest.fixture(scope="module")
def scene_and_grid():
    scene = PlanningScene.build(load_robot("planar2"), random_workspace("planar2", 920001))
    return scene, queries.build_grid(scene)


def _check(scene, path, start, goal, fcl: bool):
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(wrapped_difference(path[-1], goal, np.array([True, True])), 0, atol=1e-9)
    checker = scene.exact if fcl else scene.fast
    assert not check_motions_validated(checker, path[:-1], path[1:], MotionResolution(adaptive=False)).any()


def test_astar_prm_and_rrt_smooth_solve_the_same_queries(scene_and_grid):
    scene, grid = scene_and_grid
    problems = queries.far_apart_queries(scene, 3, np.random.default_rng(0), grid)
    roadmap = baselines.RoadmapPRM(scene, vertices=1500)
    assert roadmap.build_ms > 0 and len(roadmap.roadmap.vertices) == 1500
    astar = baselines.make_baseline("astar", scene, grid)
    for start, goal in problems:
        path = astar.solve(start, goal, 5.0)
        assert path is not None
        np.testing.assert_allclose(path[0], start)
        for name in ("prm", "prm-smooth", "rrt-smooth"):
            path = baselines.make_baseline(name, scene, grid, roadmap).solve(start, goal, 5.0)
            assert path is not None, name
            _check(scene, path, start, goal, fcl=name.endswith("smooth"))


def test_astar_finds_nothing_across_grid_components():
    from service.workspace import Circle, Workspace

    scene = PlanningScene.build(load_robot("planar2"),
                                Workspace.from_primitives([Circle((0.0, 0.25), 0.06), Circle((0.0, -0.25), 0.06)]))
    grid = queries.build_grid(scene)
    assert baselines.make_baseline("astar", scene, grid).solve(np.array([0.0, 0.0]), np.array([3.1, 0.0]), 5) is None
    with pytest.raises(ValueError, match="needs a C-space grid"):
        baselines.make_baseline("astar", scene, None)
