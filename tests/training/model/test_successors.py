"""Shortest-path successors on a real grid dataset: neighbours, on a shortest path, none at the goal."""

import numpy as np
import pytest

from service.robots import load_robot
from training.cli import main
from training.dataset.grid_labels import grid_spacing_rad
from training.dataset.reader import LabelDataset
from training.model.successors import TOLERANCE_RAD, GridSuccessors


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    out = tmp_path_factory.mktemp("successors") / "data"
    assert main(["dataset", "--robot", "planar2", "--workspaces", "1", "--goals", "4", "--grid", "24", "--out",
                 str(out), "--no-progress"]) == 0
    return LabelDataset(out).read(0)


def test_successors_are_neighbours_one_step_down_a_shortest_path(sample):
    robot = load_robot("planar2")
    lookup = GridSuccessors(robot, 24)
    goals, cells = np.nonzero(np.isfinite(sample.costs))
    successor, step = lookup.successors(sample.configurations, sample.costs, goals, cells)
    has = step > 0
    assert has.mean() > 0.95  # every finite cell but the goals has one
    spacing = grid_spacing_rad(robot, 24)
    offset = (successor[has] - sample.configurations[cells[has]]) / spacing
    np.testing.assert_allclose(offset, np.round(offset), atol=1e-9)
    assert np.abs(np.round(offset)).max() == 1 and np.all(np.abs(np.round(offset)).sum(axis=1) >= 1)
    # the successor's own label: one step length less (it wraps across ±π on the continuous joints)
    wrapped = np.mod(successor[has] + np.pi, 2 * np.pi) - np.pi
    flat = [int(np.argmin(np.linalg.norm(sample.configurations - w, axis=1))) for w in wrapped[:200]]
    here = sample.costs[goals[has][:200], cells[has][:200]]
    ahead = sample.costs[goals[has][:200], flat]
    np.testing.assert_allclose(here - ahead, step[has][:200], atol=TOLERANCE_RAD)


def test_the_goal_cell_has_no_successor(sample):
    lookup = GridSuccessors(load_robot("planar2"), 24)
    goals = np.arange(len(sample.goal_indices))
    _, step = lookup.successors(sample.configurations, sample.costs, goals, sample.goal_indices)
    np.testing.assert_array_equal(step, 0.0)


def test_roadmap_successors_are_vertices_one_edge_down_a_shortest_path(tmp_path):
    from service.roadmap.neighbours import wrapped_distances
    from training.model.successors import RoadmapSuccessors

    out = tmp_path / "roadmap"
    assert main(["dataset", "--robot", "gen3", "--workspaces", "1", "--goals", "3", "--prm-vertices", "400", "--out",
                 str(out), "--no-progress"]) == 0
    sample = LabelDataset(out).read(0)
    robot = load_robot("gen3")
    goals, vertices = np.nonzero(np.isfinite(sample.costs))
    successor, step = RoadmapSuccessors(robot).successors(sample.configurations, sample.costs, goals, vertices)
    has = step > 0
    at_goal = vertices == sample.goal_indices[goals]
    assert not has[at_goal].any() and has[~at_goal].mean() > 0.9
    # the successor is a roadmap vertex (up to the unwrapping of the continuous joints) one step closer
    index = [int(np.argmin(wrapped_distances(robot, sample.configurations, s[None]))) for s in successor[has][:300]]
    np.testing.assert_allclose(wrapped_distances(robot, sample.configurations[index], successor[has][:300]), 0,
                               atol=1e-9)
    drop = sample.costs[goals[has][:300], vertices[has][:300]] - sample.costs[goals[has][:300], index]
    np.testing.assert_allclose(drop, step[has][:300], atol=TOLERANCE_RAD)
    np.testing.assert_allclose(np.linalg.norm(successor - sample.configurations[vertices], axis=1)[has], step[has],
                               rtol=1e-9)
