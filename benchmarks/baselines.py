"""The paper's comparison planners on the same scenes and checkers: A* on the C-space grid (planar2, arm3), and
OMPL's RRT and RRT-Connect, and a PRM of 8,000 vertices (the dataset labeller's roadmap: batched checks, scipy
k-d tree and Dijkstra; OMPL's own PRM deadlocks with Python callbacks, see ``service.planner.sampling``), each
optionally followed by the planner's shortcutting; and a dynamic roadmap (``benchmarks.drm_baseline``: the
dataset labeller's cached roadmap invalidated for the scene). The PRM's roadmap is built once per scene, the
dynamic roadmap invalidated once per scene; that ``build_ms`` is reported apart from the per-query time.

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
from service.planner.shortcut import ShortcutOptions, shortcut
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
        return _smoothed(self.scene, path, deadline)


class RoadmapQueries:
    """Queries on a fixed roadmap: start and goal joined to their ``neighbours`` nearest candidate vertices
    (wrapped distance) by fast-checked straight motions, then Dijkstra (scipy) over the roadmap.

    vertices (V, dof) rad; graph: symmetric (V, V) csr of free edge lengths (rad); candidates (V,) bool: vertices
    that may be joined to a query (default all).
    """

    def __init__(self, scene: PlanningScene, vertices: np.ndarray, graph, neighbours: int,
                 candidates: np.ndarray | None = None) -> None:
        from scipy.sparse.csgraph import dijkstra

        self.scene, self.vertices, self.graph, self.neighbours = scene, vertices, graph, neighbours
        self._dijkstra = dijkstra
        self.continuous = np.asarray(scene.robot.continuous_joints, dtype=bool)
        self.candidates = np.arange(len(vertices)) if candidates is None else np.flatnonzero(candidates)

    def _attach(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Candidate vertices (n,) reachable from q by a free straight motion among its nearest, and the lengths."""
        pool = self.vertices[self.candidates]
        distance = np.linalg.norm(wrapped_difference(q, pool, self.continuous), axis=1)
        nearest = np.argsort(distance)[:self.neighbours]
        targets = q + wrapped_difference(q, pool[nearest], self.continuous)
        free = ~check_motions_validated(self.scene.fast, np.repeat(q[None], len(nearest), axis=0), targets,
                                        MotionResolution())
        return self.candidates[nearest[free]], distance[nearest[free]]

    def solve(self, start: np.ndarray, goal: np.ndarray, seconds: float) -> np.ndarray | None:
        del seconds  # the query is a bounded amount of work
        direct = not check_motions_validated(self.scene.fast, start[None], (start + wrapped_difference(
            start, goal, self.continuous))[None], MotionResolution())[0]
        if direct:
            return _unwrapped(np.stack([start, goal]), self.continuous)
        from_start, start_cost = self._attach(start)
        to_goal, goal_cost = self._attach(goal)
        if not len(from_start) or not len(to_goal):
            return None
        distances, predecessors = self._dijkstra(self.graph, directed=False, indices=from_start,
                                                 return_predecessors=True)  # (S, V) each
        total = start_cost[:, None] + distances[:, to_goal] + goal_cost[None, :]  # (S, G)
        if not np.isfinite(total).any():
            return None
        source, target = np.unravel_index(int(np.argmin(total)), total.shape)
        chain = [int(to_goal[target])]
        while predecessors[source, chain[-1]] >= 0:
            chain.append(int(predecessors[source, chain[-1]]))
        path = np.concatenate([start[None], self.vertices[chain[::-1]], goal[None]])
        return _unwrapped(path, self.continuous)


class RoadmapPRM(RoadmapQueries):
    """Multi-query PRM: ``vertices`` free samples of this scene joined to their ``neighbours`` nearest (wrapped
    distance) by fast-checked straight motions, built per scene (``build_ms``); queries as ``RoadmapQueries``."""

    def __init__(self, scene: PlanningScene, vertices: int = 8000, neighbours: int = 12, seed: int = 0) -> None:
        from training.dataset.prm_labels import PRMLabelOptions, build_prm

        began = time.perf_counter()
        self.roadmap = build_prm(scene.robot, scene.fast, PRMLabelOptions(vertices=vertices, goals=1,
                                                                           neighbours=neighbours),
                                 np.random.default_rng(seed))
        graph = self.roadmap.graph()
        super().__init__(scene, self.roadmap.vertices, (graph + graph.T).tocsr(), neighbours)
        self.build_ms = (time.perf_counter() - began) * 1e3


class SmoothedRoadmap:
    """A roadmap baseline (PRM, dynamic roadmap) followed by the planner's shortcutting, re-validated with FCL."""

    def __init__(self, roadmap) -> None:  # RoadmapPRM or benchmarks.drm_baseline.DynamicRoadmap
        self.roadmap, self.scene, self.build_ms = roadmap, roadmap.scene, roadmap.build_ms

    def solve(self, start: np.ndarray, goal: np.ndarray, seconds: float) -> np.ndarray | None:
        path = self.roadmap.solve(start, goal, seconds)
        if path is None:
            return None
        return _smoothed(self.scene, path, time.perf_counter() + seconds)


def _smoothed(scene: PlanningScene, path: np.ndarray, deadline: float) -> np.ndarray:
    smoothed = shortcut(scene, path, ["baseline"] * (len(path) - 1), ShortcutOptions(SMOOTHING_ROUNDS),
                        MotionResolution(), deadline).waypoints
    return smoothed if first_invalid_edge(scene, smoothed, MotionResolution(adaptive=False)) is None else path


BASELINES = ("astar", "rrt", "rrtconnect", "rrt-smooth", "prm", "prm-smooth", "drm", "drm-smooth")


def make_baseline(name: str, scene: PlanningScene, grid: Grid | None, prm: RoadmapPRM | None = None,
                  drm=None):
    """A baseline by row name; "astar" needs the scene's grid; "prm"/"prm-smooth" share ``prm`` when given,
    "drm"/"drm-smooth" share ``drm`` (a ``benchmarks.drm_baseline.DynamicRoadmap``; built when not given)."""
    if name in ("prm", "prm-smooth"):
        prm = prm or RoadmapPRM(scene)
        return prm if name == "prm" else SmoothedRoadmap(prm)
    if name in ("drm", "drm-smooth"):
        if drm is None:
            from benchmarks.drm_baseline import DynamicRoadmap

            drm = DynamicRoadmap(scene)
        return drm if name == "drm" else SmoothedRoadmap(drm)
    if name == "astar":
        if grid is None:
            raise ValueError(f"A* needs a C-space grid; {scene.robot.name} has none")
        return GridAStar(scene, grid)
    planner = {"rrt": "rrt", "rrtconnect": "rrtconnect", "rrt-smooth": "rrtconnect"}[name]
    return SampledBaseline(scene, planner, smooth=name.endswith("-smooth"))
