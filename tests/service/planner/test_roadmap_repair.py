"""The roadmap repair: a robot folder's roadmap.npz is invalidated per scene and repairs before RRT-Connect."""

import logging
import shutil
import time

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from service.collision.motion import MotionResolution, check_motions_validated
from service.planner import Planner, PlanningScene, PlanOptions, roadmap_repair
from service.planner.result import path_length_rad
from service.planner.roadmap_repair import (
    ROADMAP_FILE,
    LaterEdgePass,
    roadmap_fingerprint,
    robot_roadmap,
    warm_up,
)
from service.roadmap import kernels
from service.roadmap.cache import save_roadmap
from service.roadmap.neighbours import wrapped_differences
from service.roadmap.roadmap import RoadmapSpec, build_roadmap
from service.roadmap.validity import (
    InconsistentEdgeStatusError,
    extend_validity,
    known_edge_pass,
)
from service.robots import load_robot
from service.robots.registry import robot_folder
from service.scenes import random_workspace
from service.workspace import Box, Workspace

VALIDATION = MotionResolution(adaptive=False)


@pytest.fixture(autouse=True, scope="module")
def repair_on():
    """The suite turns the repair off (tests/conftest.py); these tests are about it."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("C2G_ROADMAP_REPAIR", "1")
        yield


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A model store whose gen3 folder ships a small roadmap (600 vertices)."""
    root = tmp_path_factory.mktemp("store")
    shutil.copytree(robot_folder("gen3"), root / "gen3", ignore=shutil.ignore_patterns(ROADMAP_FILE))
    robot = load_robot("gen3", [root])
    save_roadmap(build_roadmap(robot, RoadmapSpec(vertices=600, neighbours=10, seed=5)), root / "gen3" / ROADMAP_FILE)
    return root


@pytest.fixture(scope="module")
def scene(store):
    robot = load_robot("gen3", [store])
    scene = PlanningScene.build(robot, random_workspace("gen3", 920031))
    assert scene.roadmap is not None and scene.roadmap.validity(60.0) is not None
    return scene


def test_the_repair_can_be_turned_off(store, monkeypatch):
    monkeypatch.setenv("C2G_ROADMAP_REPAIR", "0")
    robot = load_robot("gen3", [store])
    assert warm_up(robot) is None and PlanningScene.build(robot, random_workspace("gen3", 1)).roadmap is None


def test_only_robots_that_ship_a_roadmap_get_one(store, tmp_path):
    assert robot_roadmap(load_robot("gen3", [store])) is not None and warm_up(load_robot("gen3", [store])) > 0
    planar2 = load_robot("planar2")
    assert robot_roadmap(planar2) is None and warm_up(planar2) is None
    assert PlanningScene.build(planar2, random_workspace("planar2", 1)).roadmap is None
    assert PlanningScene.build(load_robot("gen3", [store]), random_workspace("gen3", 1), roadmap=False).roadmap is None


def test_a_roadmap_of_another_urdf_is_refused_and_the_planner_keeps_rrtconnect(store, tmp_path, caplog):
    shutil.copytree(store / "gen3", tmp_path / "gen3")
    urdf = tmp_path / "gen3" / "robot.urdf"
    urdf.write_text(urdf.read_text() + "\n<!-- edited -->\n")
    with caplog.at_level(logging.WARNING):
        assert robot_roadmap(load_robot("gen3", [tmp_path])) is None
    assert "another URDF" in caplog.text


def test_without_a_model_the_roadmap_repairs_between_connected_vertices(scene):
    validity = scene.roadmap.validity(0.0)
    _, component = connected_components(validity.graph(), directed=False)
    free = np.flatnonzero(validity.vertex_free)
    largest = free[component[free] == np.argmax(np.bincount(component[free]))]
    rng = np.random.default_rng(2)
    planner = Planner(scene, PlanOptions(use_model=False, smooth=False, timeout_ms=5000))
    roadmap_plans = 0
    for _ in range(4):
        i, j = rng.choice(largest, 2, replace=False)
        start, goal = validity.vertices[i], validity.vertices[j]
        result = planner.plan(start, goal)
        assert result.success, result.message
        np.testing.assert_array_equal(result.waypoints[0], start)
        assert not check_motions_validated(scene.exact, result.waypoints[:-1], result.waypoints[1:],
                                           VALIDATION).any()
        if result.planner.value == "roadmap":
            assert set(result.segment_planners) == {"roadmap"}
            roadmap_plans += 1
    assert roadmap_plans == 4


def test_with_several_roots_the_path_grows_from_the_one_nearest_the_goal_along_the_roadmap(scene):
    """Dijkstra from every root at once: a root one roadmap edge from the goal wins over a far one."""
    validity = scene.roadmap.validity(0.0)
    graph = (validity.graph() + validity.graph().T).tocsr()
    _, component = connected_components(graph, directed=False)
    free = np.flatnonzero(validity.vertex_free)
    largest = free[component[free] == np.argmax(np.bincount(component[free]))]
    goal_index = int(largest[0])
    near = int(graph[goal_index].indices[0])
    far = int(largest[np.argmax(np.linalg.norm(validity.vertices[largest] - validity.vertices[goal_index], axis=1))])
    roots = validity.vertices[[far, near]]
    found = scene.roadmap.solve(roots, validity.vertices[goal_index], 0.0)
    assert found is not None
    root, path = found
    assert root == 1
    np.testing.assert_array_equal(path[0], roots[1])
    assert len(path) <= 3  # root, perhaps its roadmap twin, goal
    assert not check_motions_validated(scene.exact, path[:-1], path[1:], VALIDATION).any()


def test_a_scene_given_an_earlier_edge_pass_reuses_it_and_matches_one_that_computed_it(scene):
    """What a replica that fetched the workspace does with the stored edge pass (service.app.roadmap_record)."""
    computed = scene.roadmap.validity(0.0)
    assert not scene.roadmap.edges_reused
    again = PlanningScene.build(scene.robot, scene.workspace,
                                roadmap_edges=(computed.edge_status.copy(), computed.edge_evaluated.copy()))
    reused = again.roadmap.validity(60.0)
    assert again.roadmap.edges_reused and reused.stats["seconds"]["edges"] < computed.stats["seconds"]["edges"]
    for name in ("vertex_free", "vertex_bounds", "edge_status", "edge_evaluated"):
        np.testing.assert_array_equal(getattr(reused, name), getattr(computed, name))
    calls = []
    again.roadmap.when_ready(calls.append)  # already done: called at once
    assert calls == [reused]


def test_an_edge_pass_that_does_not_fit_the_workspace_is_computed_again(scene, caplog):
    computed = scene.roadmap.validity(0.0)
    ends_collide = np.flatnonzero(computed.edge_status == kernels.BLOCKED_ENDPOINT)
    assert len(ends_collide)
    wrong_end = computed.edge_status.copy()
    wrong_end[ends_collide[0]] = kernels.FREE  # free, though an end vertex collides here
    cases = [(wrong_end, computed.edge_evaluated), (computed.edge_status[:-1], computed.edge_evaluated[:-1]),
             (computed.edge_status.astype(np.int64), computed.edge_evaluated),
             (np.full_like(computed.edge_status, 7), computed.edge_evaluated)]
    for status, evaluated in cases:
        with pytest.raises(InconsistentEdgeStatusError):
            known_edge_pass(scene.roadmap.roadmap, computed.vertex_free, status, evaluated)
    with caplog.at_level(logging.WARNING):
        rebuilt = PlanningScene.build(scene.robot, scene.workspace, roadmap_edges=(wrong_end, computed.edge_evaluated))
        validity = rebuilt.roadmap.validity(60.0)
    assert not rebuilt.roadmap.edges_reused and "refused" in caplog.text
    np.testing.assert_array_equal(validity.edge_status, computed.edge_status)


def test_the_roadmap_fingerprint_names_the_roadmap(store):
    small, shipped = roadmap_fingerprint(load_robot("gen3", [store])), roadmap_fingerprint(load_robot("gen3"))
    assert small is not None and shipped is not None and small != shipped
    assert roadmap_fingerprint(load_robot("gen3", [store])) == small
    assert roadmap_fingerprint(load_robot("planar2")) is None


def test_an_edge_pass_computed_elsewhere_is_asked_for_after_its_wait_and_computed_here_only_if_missing(scene,
                                                                                                     caplog):
    computed = scene.roadmap.validity(0.0)
    known = (computed.edge_status.copy(), computed.edge_evaluated.copy())
    asked = []

    def stored_later():
        asked.append(time.perf_counter())
        return known

    began = time.perf_counter()
    waited = PlanningScene.build(scene.robot, scene.workspace, roadmap_edges=LaterEdgePass(0.3, stored_later))
    assert waited.roadmap.validity(0.0) is None  # not before the wait
    reused = waited.roadmap.validity(60.0)
    assert asked and asked[0] - began >= 0.3 and waited.roadmap.edges_reused
    np.testing.assert_array_equal(reused.edge_status, computed.edge_status)
    for fetch in (lambda: None, lambda: 1 / 0):  # not there after the wait, or the fetch failed: computed here
        with caplog.at_level(logging.ERROR):
            alone = PlanningScene.build(scene.robot, scene.workspace, roadmap_edges=LaterEdgePass(0.05, fetch))
            validity = alone.roadmap.validity(60.0)
        assert not alone.roadmap.edges_reused
        np.testing.assert_array_equal(validity.edge_status, computed.edge_status)
    assert "fetching the roadmap edge pass failed" in caplog.text


def _eager_distance(robot, roadmap, validity, roots, goal) -> float:
    """The reference search: every new edge checked first (self and table too), then Dijkstra from all roots."""
    base = len(validity.vertices)
    extended = extend_validity(robot, roadmap, validity, np.concatenate([roots, goal[None]]), query=True)
    return dijkstra(extended.graph(), directed=False, indices=base + np.arange(len(roots)), min_only=True)[
        base + len(roots)]


def _free_samples(robot, scene, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = robot.sample_configurations(rng, 20 * count)
    return q[~scene.fast.check_validated(q)][:count]


def test_the_lazy_query_finds_a_shortest_path_as_the_search_over_every_checked_edge_does(scene, store, monkeypatch):
    """Lazy in the self/table check, with its searches capped or not: the same reachability and path length as
    checking every new edge first, and every edge of the path free for the fast checker's motion check."""
    robot, roadmap = scene.robot, scene.roadmap.roadmap
    open_scene = PlanningScene.build(robot, Workspace.from_primitives([Box((0.45, 0.0, 0.35), (0.2, 0.2, 0.2))]))
    checks, lazy = [], [0]  # (lazy rounds, edges checked, edges failed) per self/table check
    checked = roadmap_repair.self_table_edges_free

    def counted(*args):
        passed = checked(*args)
        checks.append((lazy[0], len(passed), int((~passed).sum())))
        return passed

    monkeypatch.setattr(roadmap_repair, "self_table_edges_free", counted)
    samples = _free_samples(robot, scene, 150, seed=8)
    queries = [(scene, samples[i:i + 4], samples[i + 4]) for i in range(0, 150, 5)]
    # in a scene with one box: roots whose motion to the goal hits the robot itself or the table; the first search
    # takes that direct edge (no path is shorter), its check fails, and the search runs again without it
    ends = _free_samples(robot, open_scene, 2000, seed=9).reshape(1000, 2, -1)
    motions = ends[:, 0] + wrapped_differences(robot, ends[:, 0], ends[:, 1])
    hits_itself = ~checked(robot, roadmap, ends[:, 0], motions)
    queries += [(open_scene, ends[i, :1], ends[i, 1]) for i in np.flatnonzero(hits_itself)[:6]]
    solved = 0
    for where, roots, goal in queries:
        validity = where.roadmap.validity(60.0)
        reference = _eager_distance(robot, roadmap, validity, roots, goal)
        for rounds in (0, 1, roadmap_repair.LAZY_ROUNDS):
            lazy[0] = rounds
            found = roadmap_repair.query_roadmap(robot, roadmap, validity, roots, goal, lazy_rounds=rounds)
            assert (found is None) == (not np.isfinite(reference))
            if found is None:
                continue
            root, path = found
            np.testing.assert_array_equal(path[0], roots[root])
            np.testing.assert_allclose(path_length_rad(path), reference, rtol=1e-9)
            assert not check_motions_validated(where.fast, path[:-1], path[1:], VALIDATION).any()
            solved += 1
    assert len(queries) == 36 and solved >= 50
    # some searches took a new edge that then failed (a path's few new edges checked, not all at once)
    assert any(rounds > 0 and edges <= 3 and failed for rounds, edges, failed in checks)


def test_a_goal_whose_every_join_fails_ends_the_query_before_any_search(scene, monkeypatch):
    """A goal every join of which hits the robot itself or the table: no path; its shortest join is checked, then its
    other joins at once, and nothing else (no search, the roots' many joins unchecked)."""
    robot, roadmap = scene.robot, scene.roadmap.roadmap
    validity = scene.roadmap.validity(60.0)
    samples = _free_samples(robot, scene, 9, seed=11)
    roots, goal = samples[:8], samples[8]
    assert roadmap_repair.query_roadmap(robot, roadmap, validity, roots, goal) is not None
    checked, sizes, searches = roadmap_repair.self_table_edges_free, [], []

    def fails_at_the_goal(robot_, roadmap_, q_from, q_to):
        sizes.append(len(q_from))
        at_goal = [np.abs(wrapped_differences(robot, q, np.broadcast_to(goal, q.shape))).max(axis=1) < 1e-9
                   for q in (q_from, q_to)]
        return checked(robot_, roadmap_, q_from, q_to) & ~(at_goal[0] | at_goal[1])

    search = roadmap_repair.dijkstra
    monkeypatch.setattr(roadmap_repair, "self_table_edges_free", fails_at_the_goal)
    monkeypatch.setattr(roadmap_repair, "dijkstra", lambda *args, **kwargs: searches.append(1) or search(*args,
                                                                                                         **kwargs))
    assert roadmap_repair.query_roadmap(robot, roadmap, validity, roots, goal) is None
    extended = extend_validity(robot, roadmap, validity, np.concatenate([roots, goal[None]]), query=True,
                               self_table=False)
    joins = extended.edges[len(validity.edges):]
    free_goal_joins = np.count_nonzero((joins[:, 1] == len(validity.vertices) + len(roots))
                                       & extended.edge_free[len(validity.edges):])
    assert searches == [] and sizes[0] == 1 and sum(sizes) == free_goal_joins < len(joins) / 4


def test_every_query_checks_the_goal_s_shortest_join_first_and_keeps_its_answer(scene, monkeypatch):
    """The first self/table check of a query is the goal's shortest join alone; the answers stay those of the search
    over every checked edge."""
    robot, roadmap = scene.robot, scene.roadmap.roadmap
    validity = scene.roadmap.validity(60.0)
    samples = _free_samples(robot, scene, 45, seed=12)
    checked, sizes = roadmap_repair.self_table_edges_free, []

    def counted(*args):
        sizes.append(len(args[2]))
        return checked(*args)

    monkeypatch.setattr(roadmap_repair, "self_table_edges_free", counted)
    solved = 0
    for k in range(0, 45, 5):
        roots, goal = samples[k:k + 4], samples[k + 4]
        sizes.clear()
        found = roadmap_repair.query_roadmap(robot, roadmap, validity, roots, goal)
        reference = _eager_distance(robot, roadmap, validity, roots, goal)
        assert (found is None) == (not np.isfinite(reference))
        if found is not None:
            np.testing.assert_allclose(path_length_rad(found[1]), reference, rtol=1e-9)
            solved += 1
        assert not sizes or sizes[0] == 1  # the goal's shortest join, alone
    assert solved >= 5


def test_a_search_graph_is_the_workspace_s_free_graph_with_the_query_s_edges_added(scene):
    """The free roadmap's graph, built once per workspace, padded and with a query's usable new edges added: the same
    csr matrix (entries and their order) as building it from every usable edge at once."""
    robot, roadmap = scene.robot, scene.roadmap.roadmap
    validity = scene.roadmap.validity(60.0)
    samples = _free_samples(robot, scene, 5, seed=13)
    extended = extend_validity(robot, roadmap, validity, samples, query=True, self_table=False)
    first_new, size = len(validity.edges), len(extended.vertices)
    usable = extended.edge_free
    usable[first_new::3] = False  # some new edges dropped, as failed lazy checks drop them
    assert validity.graph() is validity.graph()  # built once
    added = roadmap_repair._with_edges(validity.graph(), extended, first_new + np.flatnonzero(usable[first_new:]),
                                       size)
    edges = extended.edges[usable]
    at_once = csr_matrix((extended.costs[usable], (edges[:, 0], edges[:, 1])), shape=(size, size))
    assert added.shape == at_once.shape and added.nnz == at_once.nnz > validity.graph().nnz
    np.testing.assert_array_equal(added.indptr, at_once.indptr)
    np.testing.assert_array_equal(added.indices, at_once.indices)
    np.testing.assert_array_equal(added.data, at_once.data)
