"""Extra vertices appended to an invalidated roadmap: how they are joined and which of their edges are kept."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from service.roadmap import kernels
from service.roadmap.neighbours import wrapped_differences
from service.roadmap.roadmap import RoadmapSpec, build_roadmap, edge_motion, obstacle_free_checker, sphere_levers
from service.roadmap.validity import _connect_extra, extend_validity, invalidate_roadmap, self_table_edges_free
from service.workspace import Box, Workspace


@pytest.fixture(scope="module")
def roadmap(gen3):
    return build_roadmap(gen3, RoadmapSpec(vertices=200, neighbours=6, seed=4))


@pytest.fixture(scope="module")
def validity(gen3, roadmap):
    """One box in front of the robot: it blocks some edges and leaves room for motions that only self-collide."""
    return invalidate_roadmap(gen3, roadmap, Workspace.from_primitives([Box((0.45, 0.0, 0.35), (0.2, 0.2, 0.2))]))


def _free_configurations(robot, count: int, seed: int) -> np.ndarray:
    """``count`` configurations free of self-collision and the table."""
    rng = np.random.default_rng(seed)
    checker = obstacle_free_checker(robot)
    found = np.empty((0, robot.dof))
    while len(found) < count:
        q = robot.sample_configurations(rng, 4 * count)
        found = np.concatenate([found, q[~checker.check_validated(q)]])
    return found[:count]


def test_a_query_joins_each_root_to_roadmap_vertices_and_to_the_goal_never_to_another_root(gen3, roadmap, validity):
    extra = _free_configurations(gen3, 6, seed=1)  # five roots, then the goal
    count, k = len(validity.vertices), roadmap.spec.neighbours
    pairs = _connect_extra(gen3, validity.vertices, np.concatenate([validity.vertex_free, np.ones(6, bool)]),
                           extra, k, query=True)
    roots, goal = count + np.arange(5), count + 5
    assert not (np.isin(pairs[:, 0], roots) & np.isin(pairs[:, 1], roots)).any()
    for root in roots:
        assert [root, goal] in pairs.tolist()
    for vertex in [*roots, goal]:
        old = pairs[(pairs == vertex).any(axis=1)].min(axis=1)
        old = old[old < count]
        assert len(old) == k and validity.vertex_free[old].all()
    # without ``query`` (a workspace's goal regions) an extra vertex's nearest may be another extra vertex
    close = np.concatenate([extra[:1], extra[:1] + 1e-3])
    pairs = _connect_extra(gen3, validity.vertices, np.concatenate([validity.vertex_free, np.ones(2, bool)]),
                           close, k, query=False)
    assert [count, count + 1] in pairs.tolist()


def _self_colliding_motion(robot, roadmap, validity) -> np.ndarray:
    """Two configurations free of self-collision, the table and the obstacles whose motion (the shorter way round
    on continuous joints, as an edge's) misses the obstacles but not the robot itself or the table (2, dof)."""
    ends = _free_configurations(robot, 2000, seed=5)
    passes = self_table_edges_free(robot, roadmap, ends[:1000],
                                   ends[:1000] + wrapped_differences(robot, ends[:1000], ends[1000:]))
    for first in np.flatnonzero(~passes):
        pair = ends[[first, 1000 + first]]
        joined = extend_validity(robot, roadmap, validity, pair, query=True, self_table=False)
        direct = (joined.edges == [len(validity.vertices), len(validity.vertices) + 1]).all(axis=1)
        if joined.vertex_free[-2:].all() and joined.edge_status[direct][0] == kernels.FREE:
            return pair
    raise AssertionError("no such motion among the samples")


@pytest.mark.parametrize("query", [False, True])
def test_kept_new_edges_are_free_of_self_and_table_and_only_those_that_fail_it_are_dropped(gen3, roadmap, validity,
                                                                                          query):
    """Eager: the obstacle pass first, then self/table on the edges it leaves free (those failing it dropped);
    lazy (``self_table=False``): every new edge, the obstacle pass's statuses only."""
    extra = np.concatenate([_free_configurations(gen3, 40, seed=2), _self_colliding_motion(gen3, roadmap, validity)])
    count, first_new = len(validity.vertices), len(validity.edges)
    eager = extend_validity(gen3, roadmap, validity, extra, query=query)
    lazy = extend_validity(gen3, roadmap, validity, extra, query=query, self_table=False)
    vertices = lazy.vertices
    new = lazy.edges[first_new:]
    assert (new.max(axis=1) >= count).all()
    delta, _ = edge_motion(gen3, vertices, new, sphere_levers(obstacle_free_checker(gen3)))
    passes = self_table_edges_free(gen3, roadmap, vertices[new[:, 0]], vertices[new[:, 0]] + delta)
    obstacle_free = lazy.edge_status[first_new:] == kernels.FREE
    kept = ~obstacle_free | passes
    np.testing.assert_array_equal(eager.edges[first_new:], new[kept])
    np.testing.assert_array_equal(eager.edge_status[first_new:], lazy.edge_status[first_new:][kept])
    assert (~obstacle_free).any() and (obstacle_free & passes).any()
    if query:  # the last root's motion to the goal collides with the robot or the table: dropped
        assert (obstacle_free & ~passes).any()
        assert [count + len(extra) - 2, count + len(extra) - 1] in new.tolist()
        assert [count + len(extra) - 2, count + len(extra) - 1] not in eager.edges[first_new:].tolist()
    assert len(validity.edges) == first_new  # the given validity is left as it was


def test_with_no_free_roadmap_vertex_a_query_joins_its_roots_to_the_goal_alone(gen3, roadmap, validity):
    blocked = dataclasses.replace(validity, vertex_free=np.zeros_like(validity.vertex_free), _trees={})
    extra = _free_configurations(gen3, 3, seed=3)
    count = len(validity.vertices)
    pairs = _connect_extra(gen3, blocked.vertices, np.concatenate([blocked.vertex_free, np.ones(3, bool)]), extra,
                           roadmap.spec.neighbours, query=True, free_tree=blocked.free_vertex_tree(gen3))
    assert pairs.tolist() == [[count, count + 2], [count + 1, count + 2]]
    extended = extend_validity(gen3, roadmap, blocked, extra, query=True)
    assert len(extended.edges) <= len(validity.edges) + 2
