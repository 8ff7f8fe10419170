"""passage_queries: FCL-free ends whose tool points lie in the family's regions, apart, solvable on the grid."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import queries
from benchmarks.family_queries import passage_queries
from service.planner import PlanningScene
from service.robots import load_robot
from service.robots.world import tool_points
from service.scenes import family_scene, query_min_l1_rad


def _check(robot_name: str, family: str, seed: int, grid_needed: bool) -> list:
    scene_info = family_scene(family, robot_name, seed)
    scene = PlanningScene.build(load_robot(robot_name), scene_info.workspace)
    grid = queries.build_grid(scene) if grid_needed else None
    pairs = passage_queries(scene, scene_info, 4, np.random.default_rng(seed), grid)
    assert len(pairs) == 4
    for start, goal in pairs:
        ends = np.stack([start, goal])
        assert not scene.exact.check(ends).any()
        assert np.abs(goal - start).sum() >= query_min_l1_rad(robot_name, passages=True)
        points = tool_points(scene.robot, ends, scene.workspace.dim)
        j = scene_info.region_of(points[:1], scene_info.start_regions)[0]
        k = scene_info.region_of(points[1:], scene_info.goal_regions)[0]
        assert k >= 0 and j >= 0
        assert scene_info.start_regions[j] != scene_info.goal_regions[k]
        if grid is not None:
            cells = [grid.nearest_free_cell(x) for x in ends]
            assert grid.components[cells[0]] == grid.components[cells[1]]
    again = passage_queries(scene, scene_info, 4, np.random.default_rng(seed), grid)
    np.testing.assert_array_equal(np.array(pairs), np.array(again))  # same generator, same queries
    return pairs


def test_planar2_circle_gaps_queries_are_solvable_and_behind_the_gaps():
    _check("planar2", "circle-gaps", 1, grid_needed=True)


@pytest.mark.parametrize("family", ["bookshelf", "tall-gap"])
def test_arm3_queries_in_the_regions_and_grid_connected(family):
    _check("arm3", family, 2, grid_needed=True)


def test_gen3_cage_queries_are_free_and_in_the_regions():
    _check("gen3", "cage", 0, grid_needed=False)


def test_the_random_family_falls_back_to_far_apart_queries():
    info = family_scene("random", "planar2", 4)
    scene = PlanningScene.build(load_robot("planar2"), info.workspace)
    grid = queries.build_grid(scene)
    pairs = passage_queries(scene, info, 3, np.random.default_rng(0), grid)
    expected = queries.far_apart_queries(scene, 3, np.random.default_rng(0), grid)
    np.testing.assert_array_equal(np.array(pairs), np.array(expected))
