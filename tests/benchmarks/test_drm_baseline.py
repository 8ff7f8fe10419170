"""The drm baseline: the cached roadmap invalidated for a real gen3 scene; returned paths are FCL-free."""

import numpy as np
import pytest
from scipy.sparse.csgraph import connected_components

from benchmarks import baselines
from benchmarks.drm_baseline import DynamicRoadmap
from service.collision.motion import MotionResolution, check_motions_validated
from service.planner import PlanningScene
from service.roadmap.roadmap import RoadmapSpec
from service.robots import load_robot
from service.scenes import random_workspace

SPEC = RoadmapSpec(vertices=400, neighbours=10, seed=3)


@pytest.fixture(scope="module")
def drm(tmp_path_factory):
    scene = PlanningScene.build(load_robot("gen3"), random_workspace("gen3", 920017))
    return DynamicRoadmap(scene, SPEC, tmp_path_factory.mktemp("cache"))


def test_the_scene_blocks_part_of_the_roadmap_and_build_time_is_reported(drm):
    validity = drm.validity
    assert drm.build_ms > 0 and drm.cache_info["built"]
    assert 0 < validity.vertex_free.sum() < len(validity.vertices)
    assert 0 < validity.edge_free.sum() < len(validity.edges)
    free_edges = validity.edges[validity.edge_free]
    assert validity.vertex_free[free_edges].all()  # no free edge touches a blocked vertex


def test_paths_between_connected_vertices_are_found_and_collision_free_under_fcl(drm):
    scene, validity = drm.scene, drm.validity
    _, component = connected_components(drm.validity.graph(), directed=False)
    free = np.flatnonzero(validity.vertex_free)
    sizes = np.bincount(component[free])
    largest = free[component[free] == np.argmax(sizes)]
    rng = np.random.default_rng(0)
    for smooth in (False, True):
        solver = baselines.make_baseline("drm-smooth" if smooth else "drm", scene, None, drm=drm)
        for _ in range(4):
            i, j = rng.choice(largest, 2, replace=False)
            start, goal = validity.vertices[i], validity.vertices[j]
            path = solver.solve(start, goal, 5.0)
            assert path is not None
            np.testing.assert_allclose(path[0], start)
            assert not check_motions_validated(scene.exact, path[:-1], path[1:],
                                               MotionResolution(adaptive=False)).any()
    assert drm.fcl_rejections == 0


def test_a_start_in_collision_has_no_path(drm):
    validity = drm.validity
    blocked = validity.vertices[np.flatnonzero(~validity.vertex_free)[0]]
    goal = validity.vertices[np.flatnonzero(validity.vertex_free)[0]]
    assert drm.solve(blocked, goal, 5.0) is None
