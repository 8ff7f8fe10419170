"""Grid cost-to-go labels: Dijkstra laws, the ±π seam, walls, and agreement with a brute-force Dijkstra."""

import heapq
import itertools
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from service.collision import FastCollisionChecker
from service.robots import load_robot
from service.scenes import random_workspace
from service.workspace import Circle, Workspace
from training.dataset.grid_labels import GridLabelOptions, grid_axes, grid_spacing_rad, label_grid

FAR_AWAY = {"planar2": [[5.0, 5.0]], "arm3": [[5.0, 5.0, 5.0]]}
ROBOTS = {name: load_robot(name) for name in ("planar2", "arm3")}


def _label(name, workspace, cells, goals, seed=0, edge_checks=1):
    robot = ROBOTS[name]
    checker = FastCollisionChecker(robot, workspace)
    options = GridLabelOptions(cells_per_joint=cells, goals=goals, edge_checks=edge_checks)
    return robot, checker, label_grid(robot, checker, options, np.random.default_rng(seed))


def _wrapped_distance(robot, q_a, q_b):
    """Joint-space distance (rad), the short way round on continuous joints; q_a (dof,), q_b (V, dof)."""
    delta = np.abs(q_b - q_a)
    delta = np.where(robot.continuous_joints, np.minimum(delta, 2 * np.pi - delta), delta)
    return np.linalg.norm(delta, axis=-1)


def _brute_force_costs(robot, checker, cells, edge_checks, goal_indices):
    """Plain heapq Dijkstra over the grid, each edge checked on its own at fractions k / (edge_checks + 1)."""
    axes = grid_axes(robot, cells)
    spacing = np.array([axis[1] - axis[0] for axis in axes])
    shape = (cells,) * robot.dof
    fractions = np.arange(1, edge_checks + 1) / (edge_checks + 1)

    def configuration(cell):
        return np.array([axes[j][i] for j, i in enumerate(cell)])

    free = {cell: not checker.check_validated(configuration(cell)[None])[0] for cell in np.ndindex(shape)}
    edge_free = {}

    def neighbours(cell):
        for delta in itertools.product((-1, 0, 1), repeat=robot.dof):
            if not any(delta):
                continue
            target = []
            for i, d, wraps in zip(cell, delta, robot.continuous_joints, strict=True):
                if not wraps and not 0 <= i + d < cells:
                    break
                target.append((i + d) % cells)
            else:
                target = tuple(target)
                if not free[target]:
                    continue
                step = np.array(delta) * spacing  # unwrapped: may step beyond ±π across the seam
                key = (min(cell, target), max(cell, target))
                if key not in edge_free:
                    interior = configuration(cell) + fractions[:, None] * step
                    edge_free[key] = not interior.size or not checker.check_validated(interior).any()
                if edge_free[key]:
                    yield target, float(np.linalg.norm(step))

    for cell in np.ndindex(shape):  # check every edge, not only those the searches reach
        if free[cell]:
            for _ in neighbours(cell):
                pass
    costs = np.full((len(goal_indices), int(np.prod(shape))), np.inf)
    for m, goal in enumerate(goal_indices):
        start = tuple(int(i) for i in np.unravel_index(goal, shape))
        best = {start: 0.0}
        heap = [(0.0, start)]
        while heap:
            cost, cell = heapq.heappop(heap)
            if cost > best[cell]:
                continue
            for target, length in neighbours(cell):
                if cost + length < best.get(target, np.inf):
                    best[target] = cost + length
                    heapq.heappush(heap, (cost + length, target))
        for cell, cost in best.items():
            costs[m, np.ravel_multi_index(cell, shape)] = cost
    return costs, free, edge_free


def test_grid_axes_wrap_continuous_joints_and_span_bounded_ones():
    robot = ROBOTS["arm3"]
    yaw, pitch, elbow = grid_axes(robot, 8)
    np.testing.assert_allclose(yaw, -np.pi + np.arange(8) * (2 * np.pi / 8))
    np.testing.assert_allclose(pitch, np.linspace(-2.0, 2.0, 8))
    np.testing.assert_allclose(elbow, np.linspace(-2.6, 2.6, 8))
    np.testing.assert_allclose(grid_spacing_rad(robot, 8), [2 * np.pi / 8, 4.0 / 7, 5.2 / 7])


def test_options_reject_bad_values():
    for bad in ({"cells_per_joint": 2}, {"cells_per_joint": 12.0}, {"goals": 0}, {"edge_checks": -1},
                {"goals": True}):
        with pytest.raises(ValueError, match="GridLabelOptions"):
            GridLabelOptions(**bad)


@pytest.mark.parametrize(("name", "cells", "edge_checks"), [("planar2", 12, 1), ("planar2", 12, 2), ("arm3", 6, 1)])
def test_agrees_with_brute_force_dijkstra(name, cells, edge_checks):
    robot, checker, labels = _label(name, random_workspace(name, 3), cells, goals=6, seed=1, edge_checks=edge_checks)
    expected, free, edge_free = _brute_force_costs(robot, checker, cells, edge_checks, labels.goal_indices)
    assert np.array_equal(labels.free, np.array([free[c] for c in np.ndindex(labels.grid_shape)]))
    assert labels.stats["edges"] == sum(edge_free.values())
    assert not all(edge_free.values())  # some edge between free cells is blocked inside: the check matters
    np.testing.assert_allclose(labels.costs, expected, rtol=1e-6)
    assert np.isinf(labels.costs).any() and np.isfinite(labels.costs).sum() > len(labels.goal_indices)


def test_labels_have_the_documented_shapes_and_counts():
    robot, checker, labels = _label("arm3", random_workspace("arm3", 0), 6, goals=5)
    assert labels.grid_shape == (6, 6, 6)
    assert labels.configurations.shape == (216, 3)
    expected = np.stack(np.meshgrid(*grid_axes(robot, 6), indexing="ij"), axis=-1).reshape(-1, 3)
    np.testing.assert_array_equal(labels.configurations, expected)
    assert labels.costs.shape == (5, 216) and labels.costs.dtype == np.float32
    assert labels.goal_indices.dtype == np.int64 and len(set(labels.goal_indices.tolist())) == 5
    assert labels.free[labels.goal_indices].all()
    assert checker.checks == labels.stats["collision_checks"]
    assert set(labels.stats["seconds"]) == {"collision", "graph", "dijkstra"}


@settings(max_examples=12, deadline=None)
@given(name=st.sampled_from(["planar2", "arm3"]), workspace_seed=st.integers(0, 10_000),
       goal_seed=st.integers(0, 2**32 - 1), edge_checks=st.integers(0, 2))
def test_dijkstra_laws_on_random_workspaces(name, workspace_seed, goal_seed, edge_checks):
    cells = 16 if name == "planar2" else 7
    robot, _, labels = _label(name, random_workspace(name, workspace_seed), cells, goals=8, seed=goal_seed,
                              edge_checks=edge_checks)
    costs, goals = labels.costs, labels.goal_indices
    # the goal costs nothing to reach from itself
    np.testing.assert_array_equal(costs[np.arange(len(goals)), goals], 0.0)
    # no finite cost in a collision cell
    assert np.isinf(costs[:, ~labels.free]).all()
    # a path is never shorter than the straight (wrapped) joint-space line to the goal
    for m, goal in enumerate(goals):
        bound = _wrapped_distance(robot, labels.configurations[goal], labels.configurations)
        finite = np.isfinite(costs[m])
        assert (costs[m, finite] >= bound[finite] * (1 - 1e-6) - 1e-6).all()
    # undirected graph: cost from goal a to goal b's cell equals cost from b to a's cell
    np.testing.assert_allclose(costs[:, goals], costs[:, goals].T, rtol=1e-6)


def test_same_seed_gives_identical_labels_and_other_seeds_other_goals():
    workspace = random_workspace("planar2", 5)
    _, _, first = _label("planar2", workspace, 20, goals=10, seed=42)
    _, _, again = _label("planar2", workspace, 20, goals=10, seed=42)
    _, _, other = _label("planar2", workspace, 20, goals=10, seed=43)
    np.testing.assert_array_equal(first.goal_indices, again.goal_indices)
    np.testing.assert_array_equal(first.costs, again.costs)
    assert not np.array_equal(first.goal_indices, other.goal_indices)


def test_empty_workspace_costs_are_octile_distances_on_the_torus():
    cells = 12
    _, _, labels = _label("planar2", Workspace.from_points(FAR_AWAY["planar2"], dim=2), cells, goals=cells**2)
    assert labels.free.all() and labels.stats["edges"] == 4 * cells**2
    step = 2 * np.pi / cells
    index = np.stack(np.unravel_index(np.arange(cells**2), (cells, cells)), axis=1)
    for m, goal in enumerate(labels.goal_indices):
        apart = np.abs(index - index[goal])
        apart = np.minimum(apart, cells - apart)
        low, high = apart.min(axis=1), apart.max(axis=1)
        np.testing.assert_allclose(labels.costs[m], step * (np.sqrt(2) * low + (high - low)), rtol=1e-6)


def test_seam_neighbours_are_one_step_apart():
    cells = 12
    _, _, labels = _label("planar2", Workspace.from_points(FAR_AWAY["planar2"], dim=2), cells, goals=cells**2)
    cost = np.empty((cells**2, cells**2), dtype=np.float32)
    cost[labels.goal_indices] = labels.costs
    step = 2 * np.pi / cells
    q = labels.configurations
    for j in range(2):  # q_j = -π (cell 0) and q_j = π - step (cell R-1): one step across the seam, not ~2π
        low = np.flatnonzero(np.isclose(q[:, j], -np.pi) & np.isclose(q[:, 1 - j], 0.0))[0]
        high = np.flatnonzero(np.isclose(q[:, j], np.pi - step) & np.isclose(q[:, 1 - j], 0.0))[0]
        assert cost[low, high] == pytest.approx(step, rel=1e-6)
        assert cost[high, low] == pytest.approx(step, rel=1e-6)


def test_arm3_yaw_wraps_and_pitch_does_not():
    robot, _, labels = _label("arm3", Workspace.from_points(FAR_AWAY["arm3"], dim=3), 8, goals=1, seed=3)
    # Only the table and self-collision matter here, and neither depends on the base yaw.
    free = labels.free.reshape(8, 8, 8)
    assert (free == free[:1]).all()
    # yaw cells 0 (-π) and 7 (π - step) are joined across the seam: their costs differ by at most one step
    yaw_step = grid_spacing_rad(robot, 8)[0]
    cost = labels.costs[0].reshape(8, 8, 8)
    finite = np.isfinite(cost[0]) & np.isfinite(cost[7])
    assert finite.sum() > 1
    assert (np.abs(cost[0][finite] - cost[7][finite]) <= yaw_step * (1 + 1e-6)).all()


def test_a_wall_of_obstacles_makes_costs_beyond_it_infinite():
    # Circles on link 1's sweep at q1 = 0 and q1 = π: every q2 collides there, so C-space splits in two bands.
    workspace = Workspace.from_primitives([Circle((0.3, 0.0), 0.05), Circle((-0.3, 0.0), 0.05)])
    cells = 24
    _, _, labels = _label("planar2", workspace, cells, goals=8, seed=0)
    free = labels.free.reshape(cells, cells)
    q1 = grid_axes(ROBOTS["planar2"], cells)[0]
    walls = np.flatnonzero(np.isclose(q1, 0.0) | np.isclose(q1, -np.pi))
    assert not free[walls].any()  # the walls are complete (each path must step through a wall column)
    upper = (q1 > 0.0)[:, None] & np.ones((1, cells), dtype=bool)
    upper = upper.ravel()
    for m, goal in enumerate(labels.goal_indices):
        beyond = ~upper if upper[goal] else upper
        assert np.isinf(labels.costs[m, beyond]).all()
        assert np.isfinite(labels.costs[m, ~beyond]).sum() > 1
    assert len({bool(upper[g]) for g in labels.goal_indices}) == 2  # goals on both sides were drawn


def test_more_goals_than_free_cells_is_an_error():
    with pytest.raises(ValueError, match="free cells"):
        _label("planar2", Workspace.from_points(FAR_AWAY["planar2"], dim=2), 5, goals=26)


def test_full_resolution_planar2_grid_builds():
    started = time.perf_counter()
    _, _, labels = _label("planar2", random_workspace("planar2", 2), 360, goals=2)
    assert labels.costs.shape == (2, 360 * 360)
    assert labels.stats["edges"] > 0 and np.isfinite(labels.costs).sum() > 2
    assert time.perf_counter() - started < 10.0
