"""Benchmark problems: held-out workspaces and far-apart start/goal pairs that are known to be solvable.

For grid robots (planar2, arm3) a query is kept only when its start and goal cells lie in one connected
component of the C-space grid graph (the grid the paper's A* uses), so failures are the planner's; for gen3
no such oracle exists and every free, far-apart pair is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import connected_components

from service.planner import PlanningScene
from service.planner.queries import far_apart_pairs
from service.scenes import query_min_l1_rad
from training.dataset.grid_labels import GridGraph, build_grid_graph

# The paper's C-space grids for A* (planar2 128², arm3 64³); gen3 has none.
GRID_CELLS = {"planar2": 128, "arm3": 64}
GRID_EDGE_CHECKS = 1


@dataclass
class Grid:
    graph: GridGraph
    components: np.ndarray  # component label per cell (colliding cells get their own)

    def nearest_free_cell(self, q: np.ndarray) -> int:
        distance = np.linalg.norm(self.graph.configurations - q, axis=1)
        distance[~self.graph.free] = np.inf
        return int(np.argmin(distance))


def build_grid(scene: PlanningScene) -> Grid | None:
    """The scene's C-space grid (fast checker), or None for robots without one."""
    cells = GRID_CELLS.get(scene.robot.name)
    if cells is None:
        return None
    graph = build_grid_graph(scene.robot, scene.fast, cells, GRID_EDGE_CHECKS)
    _, components = connected_components(graph.graph, directed=False)
    return Grid(graph, components)


def far_apart_queries(scene: PlanningScene, count: int, rng: np.random.Generator, grid: Grid | None = None,
                      min_l1_rad: float | None = None, max_draws: int = 20_000) -> list[tuple[np.ndarray, np.ndarray]]:
    """Up to ``count`` (start, goal) pairs (dof,) rad: FCL-free, at least ``min_l1_rad`` apart (sum of |Δq|),
    and with a grid, in one grid component (``min_l1_rad`` None: the robot's, service.scenes.query_min_l1_rad).
    Fewer when ``max_draws`` pairs did not yield enough."""
    threshold = query_min_l1_rad(scene.robot.name) if min_l1_rad is None else min_l1_rad

    def same_component(q: np.ndarray) -> bool:
        cells = [grid.nearest_free_cell(x) for x in q]
        return grid.components[cells[0]] == grid.components[cells[1]]

    return far_apart_pairs(scene, count, rng, threshold, same_component if grid is not None else None, max_draws)
