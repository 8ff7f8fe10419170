"""The compiled shortcut stage (``shortcut_kernels``) makes the numpy reference's decisions, and its certified flags
mean what they say: every flagged edge is free when checked on its own."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from service.collision.motion import MotionResolution, check_motions_validated
from service.model.runtime import C2GRuntime
from service.planner import PlanningScene
from service.planner.cost_functions import LearnedCost
from service.planner.descent import Descent
from service.planner.options import DescentOptions
from service.planner.shortcut import ShortcutOptions, shortcut, shortcut_reference
from service.robots import load_robot
from service.scenes import random_workspace
from tests.service.planner.conftest import MODEL_STORE

RESOLUTION = MotionResolution()


def _descent_paths(name: str, seeds: tuple[int, ...], per_scene: int, rng: np.random.Generator):
    """(scene, path) pairs: descents between random free configurations that the straight motion does not join
    (so that the paths have corners to cut), with the learned model."""
    robot = load_robot(name)
    runtime = C2GRuntime.load(MODEL_STORE / name)
    out = []
    for seed in seeds:
        scene = PlanningScene.build(robot, random_workspace(name, seed), runtime, roadmap=False)
        descent = Descent(scene, LearnedCost(runtime, scene.weights), DescentOptions(direct_first=False), RESOLUTION)
        free = [q for q in robot.sample_configurations(rng, 200) if not scene.exact.check(q[None])[0]]
        found = 0
        for a, b in zip(free[::2], free[1::2], strict=False):
            outcome = descent.run(a, b, time.perf_counter() + 5.0)
            if len(outcome.waypoints) >= 4:
                out.append((scene, outcome.waypoints))
                found += 1
            if found == per_scene:
                break
    return out


@pytest.mark.parametrize("name", ["planar2", "arm3", "gen3"])
def test_compiled_shortcut_equals_the_reference(name: str) -> None:
    rng = np.random.default_rng(31)
    cases = _descent_paths(name, (930001, 930002), 6, rng)
    assert len(cases) >= 8
    for k, (scene, path) in enumerate(cases):
        labels = ["c2g" if e % 3 else "roadmap" for e in range(len(path) - 1)]  # several labels: merging matters
        certified = rng.random(len(path) - 1) < 0.7
        options = ShortcutOptions(rounds=8, seed=k)
        assert scene.fast.compiled
        before = scene.fast.checks
        compiled = shortcut(scene, path, labels, options, RESOLUTION, time.perf_counter() + 30.0, None, certified)
        compiled_checks = scene.fast.checks - before
        before = scene.fast.checks
        reference = shortcut_reference(scene, path, labels, options, RESOLUTION, time.perf_counter() + 30.0, None,
                                       certified)
        assert compiled.waypoints.shape == reference.waypoints.shape, k
        np.testing.assert_allclose(compiled.waypoints, reference.waypoints, atol=1e-12)
        assert compiled.labels == reference.labels
        np.testing.assert_array_equal(compiled.certified, reference.certified)
        assert compiled_checks == scene.fast.checks - before  # the same configurations were evaluated
        assert len(compiled.labels) == len(compiled.certified) == len(compiled.waypoints) - 1


@pytest.mark.parametrize("name", ["planar2", "gen3"])
def test_certified_edges_are_free_on_their_own(name: str) -> None:
    """A flagged edge, checked alone at the resolution, is free; a shortcut is no longer than its input."""
    rng = np.random.default_rng(32)
    flagged = 0
    for scene, path in _descent_paths(name, (930003,), 6, rng):
        result = shortcut(scene, path, ["c2g"] * (len(path) - 1), ShortcutOptions(), RESOLUTION,
                          time.perf_counter() + 30.0, None, np.ones(len(path) - 1, dtype=bool))
        rows = result.waypoints
        marked = result.certified
        flagged += int(marked.sum())
        assert not check_motions_validated(scene.fast, rows[:-1][marked], rows[1:][marked], RESOLUTION).any()
        length = np.linalg.norm(np.diff(rows, axis=0), axis=1).sum()
        assert length <= np.linalg.norm(np.diff(path, axis=0), axis=1).sum() + 1e-9
        np.testing.assert_array_equal(rows[[0, -1]], path[[0, -1]])
    assert flagged > 0


def test_a_piece_of_a_cut_edge_is_not_certified() -> None:
    """Without any certified input edge, only the straight motions the shortcut checked itself are flagged."""
    rng = np.random.default_rng(33)
    scene, path = _descent_paths("planar2", (930004,), 1, rng)[0]
    result = shortcut(scene, path, ["c2g"] * (len(path) - 1), ShortcutOptions(), RESOLUTION,
                      time.perf_counter() + 30.0)
    kept_input_edges = {(tuple(a), tuple(b)) for a, b in itertools.pairwise(path)}
    for a, b, flag in zip(result.waypoints[:-1], result.waypoints[1:], result.certified, strict=True):
        if (tuple(a), tuple(b)) in kept_input_edges:
            assert not flag  # an input edge kept whole keeps the caller's flag (none here)
