"""Laws of PRM cost-to-go labels: zero at goals, bounded below by the straight line, symmetric, collision-free
vertices and edges (per exact FCL too), equal to a brute-force k-NN + heapq Dijkstra, the ±π seam, determinism."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from service.collision import FastCollisionChecker, FCLCollisionChecker, MotionResolution, check_motions_validated
from service.roadmap.neighbours import wrapped_differences, wrapped_distances
from service.robots import load_robot
from service.scenes import random_workspace
from service.workspace import Workspace
from training.dataset.prm_labels import PRMLabelOptions, build_prm, label_prm

SMALL = PRMLabelOptions(vertices=150, goals=8, neighbours=8)


@pytest.fixture(scope="module")
def planar2():
    return load_robot("planar2")


@pytest.fixture(scope="module")
def planar_scene(planar2):
    workspace = random_workspace("planar2", 3)
    checker = FastCollisionChecker(planar2, workspace)
    labels = label_prm(planar2, checker, SMALL, np.random.default_rng(7))
    return planar2, workspace, labels


def _wrapped_distance_py(robot, a, b) -> float:
    total = 0.0
    for x, y, continuous in zip(a, b, robot.continuous_joints, strict=True):
        d = y - x
        if continuous:
            d = (d + math.pi) % (2 * math.pi) - math.pi
        total += d * d
    return math.sqrt(total)


def _brute_force_edges(robot, vertices, neighbours, max_edge_rad):
    """Pure-Python k-NN (wrapped distance), deduplicated as sorted (i, j) pairs with i < j."""
    count = len(vertices)
    rows = [[float(x) for x in v] for v in vertices]
    edges = set()
    for i in range(count):
        dists = sorted((_wrapped_distance_py(robot, rows[i], rows[j]), j) for j in range(count) if j != i)
        for d, j in dists[:neighbours]:
            if max_edge_rad is None or d <= max_edge_rad:
                edges.add((min(i, j), max(i, j)))
    return sorted(edges)


def _heapq_dijkstra(count, edges, costs, source):
    adjacency = [[] for _ in range(count)]
    for (i, j), w in zip(edges, costs, strict=True):
        adjacency[i].append((j, w))
        adjacency[j].append((i, w))
    best = [math.inf] * count
    best[source] = 0.0
    heap = [(0.0, source)]
    while heap:
        d, v = heapq.heappop(heap)
        if d > best[v]:
            continue
        for u, w in adjacency[v]:
            if d + w < best[u]:
                best[u] = d + w
                heapq.heappush(heap, (d + w, u))
    return best


def test_labels_shapes_dtypes_and_stats(planar_scene):
    robot, _, labels = planar_scene
    v, m = SMALL.vertices, SMALL.goals
    assert labels.configurations.shape == (v, robot.dof) and labels.configurations.dtype == np.float64
    assert labels.grid_shape is None
    assert labels.free.shape == (v,) and labels.free.all()
    assert labels.goal_indices.dtype == np.int64 and len(set(labels.goal_indices.tolist())) == m
    assert labels.costs.shape == (m, v) and labels.costs.dtype == np.float32
    lower, upper = robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1]
    assert ((labels.configurations >= lower) & (labels.configurations <= upper)).all()
    stats = labels.stats
    assert 0 < stats["edges"] <= stats["candidate_edges"]
    assert stats["sampled"] >= v and stats["collision_checks"] >= stats["sampled"]
    assert set(stats["seconds"]) == {"sampling", "knn", "edge_checks", "dijkstra"}


def test_cost_to_goal_is_zero_at_the_goal(planar_scene):
    _, _, labels = planar_scene
    assert (labels.costs[np.arange(len(labels.goal_indices)), labels.goal_indices] == 0).all()


def test_costs_are_at_least_the_wrapped_straight_line(planar_scene):
    robot, _, labels = planar_scene
    q = labels.configurations
    for m, goal in enumerate(labels.goal_indices):
        straight = wrapped_distances(robot, q, q[goal][None, :])
        finite = np.isfinite(labels.costs[m])
        assert finite.sum() > 1
        assert (labels.costs[m, finite] >= straight[finite] * (1 - 1e-6) - 1e-6).all()


def test_costs_between_goals_are_symmetric(planar_scene):
    _, _, labels = planar_scene
    between = labels.costs[:, labels.goal_indices]
    np.testing.assert_allclose(between, between.T, rtol=1e-6)


def test_every_vertex_is_free_per_fcl(planar_scene):
    robot, workspace, labels = planar_scene
    assert not FCLCollisionChecker(robot, workspace).check_validated(labels.configurations).any()


def test_every_edge_is_free_per_fcl():
    robot = load_robot("planar2")
    workspace = random_workspace("planar2", 4)
    options = PRMLabelOptions(vertices=120, goals=4, neighbours=6)
    roadmap = build_prm(robot, FastCollisionChecker(robot, workspace), options, np.random.default_rng(1))
    edges = roadmap.edges
    assert 0 < len(edges) < len(roadmap.candidate_edges)  # some edges were rejected: the scene matters
    sample = np.random.default_rng(0).choice(len(edges), size=min(40, len(edges)), replace=False)
    q_from = roadmap.vertices[edges[sample, 0]]
    q_to = q_from + wrapped_differences(robot, q_from, roadmap.vertices[edges[sample, 1]])
    fcl_checker = FCLCollisionChecker(robot, workspace)
    assert not check_motions_validated(fcl_checker, q_from, q_to, options.motion_resolution).any()


@pytest.mark.parametrize(("robot_name", "seed", "vertices", "neighbours", "max_edge_rad"), [
    ("planar2", 0, 100, 8, None),
    ("planar2", 1, 100, 10, 0.8),
    ("arm3", 2, 80, 6, None),  # mixed continuous and bounded joints
    ("gen3", 5, 40, 5, None),
])
def test_matches_brute_force_knn_and_heapq_dijkstra(robot_name, seed, vertices, neighbours, max_edge_rad):
    robot = load_robot(robot_name)
    workspace = random_workspace(robot_name, seed)
    resolution = MotionResolution(max_link_displacement_m=0.02)
    options = PRMLabelOptions(vertices=vertices, goals=5, neighbours=neighbours, max_edge_rad=max_edge_rad,
                              motion_resolution=resolution)
    labels = label_prm(robot, FastCollisionChecker(robot, workspace), options, np.random.default_rng(seed))
    q = labels.configurations

    edges = _brute_force_edges(robot, q, neighbours, max_edge_rad)
    assert len(edges) == labels.stats["candidate_edges"]
    pairs = np.array(edges)
    q_from = q[pairs[:, 0]]
    q_to = q_from + wrapped_differences(robot, q_from, q[pairs[:, 1]])
    free = ~check_motions_validated(FastCollisionChecker(robot, workspace), q_from, q_to, resolution)
    assert int(free.sum()) == labels.stats["edges"]
    free_edges = [e for e, ok in zip(edges, free, strict=True) if ok]
    free_costs = [_wrapped_distance_py(robot, q[i], q[j]) for i, j in free_edges]

    for m, goal in enumerate(labels.goal_indices):
        expected = np.array(_heapq_dijkstra(len(q), free_edges, free_costs, int(goal)))
        assert np.array_equal(np.isinf(expected), np.isinf(labels.costs[m]))
        finite = np.isfinite(expected)
        np.testing.assert_allclose(labels.costs[m, finite], expected[finite], rtol=1e-6, atol=1e-6)


def test_edges_cross_the_seam_the_short_way(planar2):
    workspace = Workspace.from_points([[5.0, 5.0]], dim=2)  # out of reach: everything is free
    options = PRMLabelOptions(vertices=200, goals=2, neighbours=8)
    roadmap = build_prm(planar2, FastCollisionChecker(planar2, workspace), options, np.random.default_rng(3))
    assert roadmap.edge_free.all()
    q = roadmap.vertices
    a, b = q[roadmap.edges[:, 0], 0], q[roadmap.edges[:, 1], 0]
    across = ((a > np.pi - 0.4) & (b < -np.pi + 0.4)) | ((b > np.pi - 0.4) & (a < -np.pi + 0.4))
    assert across.any()
    costs = roadmap.edge_costs[across]
    assert (costs < 1.2).all()  # the unwrapped difference in q1 alone would exceed 2π - 0.8
    np.testing.assert_allclose(costs, wrapped_distances(planar2, q[roadmap.edges[across, 0]],
                                                        q[roadmap.edges[across, 1]]))


def test_wrapped_differences_take_the_short_way_and_reach_the_target():
    robot = load_robot("gen3")
    rng = np.random.default_rng(0)
    a, b = robot.sample_configurations(rng, 500), robot.sample_configurations(rng, 500)
    delta = wrapped_differences(robot, a, b)
    continuous = robot.continuous_joints
    assert (np.abs(delta[:, continuous]) <= np.pi).all()
    np.testing.assert_allclose(delta[:, ~continuous], (b - a)[:, ~continuous])
    arrived = a + delta
    np.testing.assert_allclose(np.cos(arrived[:, continuous]), np.cos(b[:, continuous]), atol=1e-12)
    np.testing.assert_allclose(np.sin(arrived[:, continuous]), np.sin(b[:, continuous]), atol=1e-12)


def test_same_seed_gives_identical_labels(planar2):
    workspace = random_workspace("planar2", 5)
    options = PRMLabelOptions(vertices=80, goals=4, neighbours=6)

    def run(seed):
        return label_prm(planar2, FastCollisionChecker(planar2, workspace), options, np.random.default_rng(seed))

    first, second, other = run(11), run(11), run(12)
    assert np.array_equal(first.configurations, second.configurations)
    assert np.array_equal(first.goal_indices, second.goal_indices)
    assert np.array_equal(first.costs, second.costs)
    assert {k: v for k, v in first.stats.items() if k != "seconds"} == \
        {k: v for k, v in second.stats.items() if k != "seconds"}
    assert not np.array_equal(first.configurations, other.configurations)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"vertices": 0}, "vertices must be an integer >= 1"),
    ({"vertices": 10, "goals": 11}, r"goals \(11\) must be <= vertices \(10\)"),
    ({"goals": 0}, "goals must be an integer >= 1"),
    ({"neighbours": 0}, "neighbours must be an integer >= 1"),
    ({"max_edge_rad": 0.0}, "max_edge_rad must be a finite number > 0"),
    ({"max_sampling_rounds": 0}, "max_sampling_rounds must be an integer >= 1"),
])
def test_bad_options_raise_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PRMLabelOptions(**kwargs)


def test_unreachable_vertex_count_raises_value_error(planar2):
    blocked = Workspace.from_points([[0.0, 0.0]], dim=2)  # a point at the shoulder: nothing is free
    options = PRMLabelOptions(vertices=20, goals=2, max_sampling_rounds=3)
    with pytest.raises(ValueError, match="could not collect 20 collision-free configurations"):
        label_prm(planar2, FastCollisionChecker(planar2, blocked), options, np.random.default_rng(0))


def test_checker_for_another_robot_is_rejected(planar2):
    gen3 = load_robot("gen3")
    checker = FastCollisionChecker(gen3, random_workspace("gen3", 0))
    with pytest.raises(ValueError, match="checker is for robot 'gen3', expected 'planar2'"):
        label_prm(planar2, checker, SMALL, np.random.default_rng(0))
