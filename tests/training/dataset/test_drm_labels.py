"""Laws of the dynamic-roadmap labeller: over 20 workspaces no edge it calls free is blocked for today's fast motion
check, few it blocks are free there, labels are today's on the same vertices or longer; the cache; extra vertices;
the dataset spec and ``label_workspace`` wiring."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from service.collision import FastCollisionChecker, MotionResolution, check_motions_validated
from service.roadmap.cache import default_cache_dir, load_or_build_roadmap, roadmap_path
from service.roadmap.roadmap import RoadmapSpec
from service.roadmap.validity import DRMOptions, invalidate_roadmap
from service.robots import load_robot
from service.scenes import family_scene, random_workspace
from training.dataset.drm_labels import label_drm
from training.dataset.generate import label_workspace
from training.dataset.spec import DatasetSpec, DatasetSpecError

SPEC = RoadmapSpec(vertices=100, neighbours=8, seed=1)


@pytest.fixture(scope="module")
def gen3():
    return load_robot("gen3")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("c2g-cache")


@pytest.fixture(scope="module")
def roadmap(gen3, cache):
    return load_or_build_roadmap(gen3, SPEC, cache)[0]


def test_free_edges_are_free_for_todays_check_over_20_workspaces(gen3, roadmap):
    mine_free = today_free = wrongly_free = wrongly_blocked = 0
    label_pairs = []
    q_from = roadmap.vertices[roadmap.edges[:, 0]]
    for seed in range(20):
        workspace = random_workspace("gen3", 1000 + seed)
        validity = invalidate_roadmap(gen3, roadmap, workspace, DRMOptions())
        checker = FastCollisionChecker(gen3, workspace)
        vertex_free = ~checker.check_validated(roadmap.vertices)
        assert not np.any(validity.vertex_free & ~vertex_free)  # a vertex called free is free
        edge_free = ~check_motions_validated(checker, q_from, q_from + roadmap.delta, MotionResolution())
        edge_free &= vertex_free[roadmap.edges].all(axis=1)
        mine = validity.edge_free
        wrongly_free += int((mine & ~edge_free).sum())
        wrongly_blocked += int((~mine & edge_free).sum())
        mine_free, today_free = mine_free + int(mine.sum()), today_free + int(edge_free.sum())
        # labels on the same vertices: today's check's graph against ours, from the same goals
        goals = np.flatnonzero(validity.vertex_free)[:5]
        count = len(roadmap.vertices)
        today = csr_matrix((roadmap.costs[edge_free], tuple(roadmap.edges[edge_free].T)), shape=(count, count))
        label_pairs.append((dijkstra(validity.graph(), directed=False, indices=goals),
                            dijkstra(today, directed=False, indices=goals)))
    assert wrongly_free == 0
    assert wrongly_blocked <= 0.02 * today_free, (wrongly_blocked, today_free)
    ours = np.concatenate([a.ravel() for a, _ in label_pairs])
    theirs = np.concatenate([b.ravel() for _, b in label_pairs])
    assert np.all(ours >= theirs - 1e-9)  # fewer free edges: never shorter
    finite = np.isfinite(theirs)
    assert np.mean(ours[finite] <= theirs[finite] + 1e-9) >= 0.9


def test_cache_is_keyed_by_urdf_and_spec_and_reloads_equal(gen3, cache, roadmap):
    again, info = load_or_build_roadmap(gen3, SPEC, cache)
    assert not info["built"] and info["bytes"] > 0
    np.testing.assert_array_equal(again.edges, roadmap.edges)
    np.testing.assert_array_equal(again.vertex_centres, roadmap.vertex_centres)
    assert again.vertex_centres.dtype == np.float32 and again.speeds.dtype == np.float32
    other = roadmap_path(cache, gen3, RoadmapSpec(vertices=100, neighbours=8, seed=1, index=1))
    assert other != roadmap_path(cache, gen3, SPEC) and gen3.urdf_sha256[:16] in other.name
    assert default_cache_dir({"C2G_CACHE_DIR": "/x/y"}).as_posix() == "/x/y"
    assert default_cache_dir({}).name == "c2g"


def test_extra_region_vertices_keep_shapes_and_laws(gen3, roadmap):
    scene = family_scene("bookshelf", "gen3", 2)
    prefer = lambda q: scene.tool_in_goal_region(gen3, q)  # noqa: E731
    labels = label_drm(gen3, roadmap, scene.workspace, DRMOptions(goals=6), np.random.default_rng(0), prefer, 0.5)
    extra = 4 * 3
    assert labels.configurations.shape == (len(roadmap.vertices) + extra, gen3.dof)
    assert labels.free[labels.goal_indices].all()
    np.testing.assert_array_equal(labels.costs[np.arange(6), labels.goal_indices], 0.0)
    assert np.all(np.isinf(labels.costs[:, ~labels.free]))
    repeat = label_drm(gen3, roadmap, scene.workspace, DRMOptions(goals=6), np.random.default_rng(0), prefer, 0.5)
    np.testing.assert_array_equal(repeat.costs, labels.costs)
    # a random workspace of the same dataset (no goal regions) has as many configurations, padded, not free
    plain = label_drm(gen3, roadmap, random_workspace("gen3", 7), DRMOptions(goals=6),
                      np.random.default_rng(0), None, 0.5)
    assert plain.configurations.shape == labels.configurations.shape
    assert not plain.free[len(roadmap.vertices):].any()


def test_dataset_spec_defaults_to_drm_and_reads_old_manifests():
    spec = DatasetSpec.create("gen3", 2, 4, prm_vertices=100)
    assert spec.labeller == "drm" and spec.roadmap_spec(3).index == 0
    assert DatasetSpec.create("gen3", 2, 4, prm_vertices=100, roadmaps=3).roadmap_spec(4).index == 1
    old = json.loads(spec.to_json())
    for name in ("labeller", "roadmaps", "roadmap_seed"):
        old.pop(name)
    assert DatasetSpec.from_json(json.dumps(old)).labeller == "prm"
    assert DatasetSpec.create("arm3", 2, 4).labeller is None
    with pytest.raises(DatasetSpecError, match="--labeller"):
        DatasetSpec.create("arm3", 2, 4, labeller="drm")
    with pytest.raises(DatasetSpecError, match="--labeller must be one of"):
        DatasetSpec.create("gen3", 2, 4, labeller="grid")


def test_label_workspace_with_the_drm_labeller_is_deterministic(cache):
    spec = DatasetSpec.create("gen3", 2, 4, prm_vertices=100)
    first, second = label_workspace(spec, 1, cache), label_workspace(spec, 1, cache)
    np.testing.assert_array_equal(first.labels.costs, second.labels.costs)
    assert first.labels.costs.shape == (4, 100) and first.labels.stats["roadmap_index"] == 0
    with pytest.raises(ValueError, match="cache"):
        label_workspace(spec, 1)


def test_cli_builds_the_roadmap_in_the_cache_and_points_the_workers_to_it(tmp_path, monkeypatch, capsys):
    from training.cli import main
    from training.dataset.generate import ROADMAP_CACHE_POINTER
    from training.dataset.reader import LabelDataset

    monkeypatch.setenv("C2G_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "data"
    assert main(["dataset", "--robot", "gen3", "--workspaces", "2", "--goals", "4", "--prm-vertices", "100",
                 "--roadmaps", "2", "--out", str(out), "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert "roadmap 1: 100 vertices" in captured.err and "workspaces/s" in captured.out
    assert json.loads((out / ROADMAP_CACHE_POINTER).read_text())["cache_dir"] == str((tmp_path / "cache").resolve())
    assert len(list((tmp_path / "cache" / "roadmaps").glob("gen3-*.npz"))) == 2
    dataset = LabelDataset(out)
    first, second = dataset.read(0), dataset.read(1)
    assert first.configurations.shape == (100, 7) and not np.array_equal(first.configurations, second.configurations)


def test_certified_self_table_edges_are_free_at_every_configuration(gen3):
    from service.roadmap.roadmap import build_roadmap, obstacle_free_checker

    certified = build_roadmap(gen3, RoadmapSpec(vertices=40, neighbours=6, seed=2, self_table_check="certified"))
    motion = build_roadmap(gen3, RoadmapSpec(vertices=40, neighbours=6, seed=2))
    np.testing.assert_array_equal(certified.vertices, motion.vertices)
    kept = {tuple(e) for e in certified.edges.tolist()}
    assert kept <= {tuple(e) for e in motion.edges.tolist()}
    t = np.linspace(0.0, 1.0, 400)
    q_from = certified.vertices[certified.edges[:, 0]]
    dense = (q_from[:, None, :] + certified.delta[:, None, :] * t[None, :, None]).reshape(-1, gen3.dof)
    assert not obstacle_free_checker(gen3).check_validated(dense).any()


def test_compiled_self_table_motion_check_matches_todays_on_family_workspaces(gen3, roadmap):
    """The extra-vertex edges' self/table check (compiled twin of today's adaptive motion check with the
    obstacle-free checker) gives the same free/blocked flag per edge as ``check_motions_validated``."""
    from service.roadmap.roadmap import (
        edge_motion,
        obstacle_free_checker,
        self_table_motion_free,
        sphere_levers,
        vertex_sphere_centres,
    )
    from service.roadmap.validity import _connect_extra, obstacle_vertex_pass, workspace_obstacles
    from training.dataset.drm_labels import sample_region_vertices

    checker = obstacle_free_checker(gen3)
    options = DRMOptions(goals=6)
    compared = blocked = 0
    for family, seed in (("bookshelf", 3), ("cage", 4), ("overhead-bar", 5)):
        scene = family_scene(family, "gen3", seed)
        obstacles = workspace_obstacles(gen3, scene.workspace, options)
        extra = sample_region_vertices(gen3, obstacles, lambda q: scene.tool_in_goal_region(gen3, q), 40,  # noqa: B023
                                       np.random.default_rng(seed), options)
        _, free = obstacle_vertex_pass(roadmap.vertex_centres, gen3, obstacles, options)
        _, extra_free = obstacle_vertex_pass(vertex_sphere_centres(checker, extra), gen3, obstacles, options)
        vertices = np.concatenate([roadmap.vertices, extra])
        pairs = _connect_extra(gen3, roadmap.vertices, np.concatenate([free, extra_free]), extra, 12, query=False)
        # add random long pairs too, so that some segments collide with the robot itself or the table
        rng = np.random.default_rng(seed)
        pairs = np.concatenate([pairs, rng.integers(0, len(vertices), size=(200, 2))]).astype(np.int32)
        delta, _ = edge_motion(gen3, vertices, pairs, sphere_levers(checker))
        q_from = vertices[pairs[:, 0]]
        fast = self_table_motion_free(checker, q_from, q_from + delta)
        today = ~check_motions_validated(checker, q_from, q_from + delta, MotionResolution())
        np.testing.assert_array_equal(fast, today)
        compared, blocked = compared + len(pairs), blocked + int((~today).sum())
    assert compared > 600 and blocked > 0


def test_roadmap_command_refuses_a_bad_size_in_one_line(capsys):
    from training.cli import main

    assert main(["roadmap", "--robot", "gen3", "--vertices", "0"]) == 2
    assert "RoadmapSpec.vertices must be an integer >= 1; got 0" in capsys.readouterr().err
