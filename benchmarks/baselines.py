"""The paper's comparison planners on the same scenes and checkers: A* on the C-space grid (planar2, arm3), and
OMPL's RRT and RRT-Connect, each optionally followed by the planner's shortcutting. PRM is missing: see
``service.planner.sampling``.

Each ``solve(start, goal, seconds)`` returns waypoints (T, dof) rad from start to goal, or None.
"""

from __future__ import annotations

import heapq
import time

import numpy as np

from benchmarks.queries import Grid
from service.collision.motion import MotionResolution, check_motions_validated
from service.planner.cost_functions import wrapped_difference
from service.planner.sampling import SamplingPlanner
from service.planner.scene import PlanningScene
from service.planner.shortcut import shortcut
from service.planner.validation import first_invalid_edge

SMOOTHING_ROUNDS = 8


class GridAStar:
    """A* over the grid graph from the start's nearest free cell to the goal's, with the straight joint-space
    distance (continuous joints wrapped) as the admissible heuristic. The path is start, cells, goal; the two
    connecting motions are checked with the fast checker. Grid edges use the grid's own checks (see grid_labels)."""

    def __init__(self, scene: PlanningScene, grid: Grid) -> None:
        self.scene, self.grid = scene, grid
        self.continuous = np.asarray(scene.robot.continuous_joints, dtype=bool)

    def solve(self, start: np.ndarray, goal: np.ndarray, seconds: float) -> np.ndarray | None:
        deadline = time.perf_counter() + seconds
        graph, configurations = self.grid.graph, self.grid.graph.configurations
        source, target = self.grid.nearest_free_cell(start), self.grid.nearest_free_cell(goal)
        if self.grid.components[source] != self.grid.components[target]:
            return None
        goal_q = configurations[target]

        def heuristic(cell: int) -> float:
            return float(np.linalg.norm(wrapped_difference(configurations[cell], goal_q, self.continuous)))

        best = {source: 0.0}
        parent = {source: -1}
        frontier = [(heuristic(source), 0.0, source)]
        closed = set()
        while frontier:
            if time.perf_counter() > deadline:
                return None
            _, cost, cell = heapq.heappop(frontier)
            if cell in closed:
                continue
            if cell == target:
                break
            closed.add(cell)
            neighbours, lengths = graph.neighbours(cell)
            for nxt, length in zip(neighbours.tolist(), lengths.tolist(), strict=True):
                new_cost = cost + length
                if new_cost < best.get(nxt, np.inf):
                    best[nxt], parent[nxt] = new_cost, cell
                    heapq.heappush(frontier, (new_cost + heuristic(nxt), new_cost, nxt))
        else:
            return None
        cells = [target]
        while parent[cells[-1]] != -1:
            cells.append(parent[cells[-1]])
        path = _unwrapped(np.concatenate([start[None], configurations[cells[::-1]], goal[None]]), self.continuous)
        ends = check_motions_validated(self.scene.fast, path[[0, -2]], path[[1, -1]], MotionResolution())
        return None if ends.any() else path


def _unwrapped(path: np.ndarray, continuous: np.ndarray) -> np.ndarray:
    """Rows made continuous across the ±π seam: each step the short way round on continuous joints."""
    steps = wrapped_difference(path[:-1], path[1:], continuous)
    return np.concatenate([path[:1], path[0] + np.cumsum(steps, axis=0)])


class SampledBaseline:
    """An OMPL planner, optionally shortcut-smoothed (and re-validated with FCL) like the c2g planner's paths."""

    def __init__(self, scene: PlanningScene, planner: str, smooth: bool) -> None:
        self.scene, self.smooth = scene, smooth
        self.resolution = MotionResolution()
        self.sampler = SamplingPlanner(scene, planner, self.resolution)

    def solve(self, start: np.ndarray, goal: np.ndarray, seconds: float) -> np.ndarray | None:
        deadline = time.perf_counter() + seconds
        path = self.sampler.solve(start, goal, seconds)
        if path is None or not self.smooth:
            return path
        smoothed, _ = shortcut(self.scene, path, ["ompl"] * (len(path) - 1), SMOOTHING_ROUNDS, self.resolution,
                               deadline)
        if first_invalid_edge(self.scene, smoothed, MotionResolution(adaptive=False)) is None:
            return smoothed
        return path


BASELINES = ("astar", "rrt", "rrtconnect", "rrt-smooth")


def make_baseline(name: str, scene: PlanningScene, grid: Grid | None):
    """A baseline by row name; "astar" needs the scene's grid."""
    if name == "astar":
        if grid is None:
            raise ValueError(f"A* needs a C-space grid; {scene.robot.name} has none")
        return GridAStar(scene, grid)
    planner = {"rrt": "rrt", "rrtconnect": "rrtconnect", "rrt-smooth": "rrtconnect"}[name]
    return SampledBaseline(scene, planner, smooth=name.endswith("-smooth"))
