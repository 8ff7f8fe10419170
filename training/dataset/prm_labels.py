"""Cost-to-go labels from a probabilistic roadmap (PRM) and Dijkstra, as c2g-HOF labels the 7-DoF arm.

Vertices are collision-free configurations drawn uniformly within the joint limits; candidate edges join
each vertex to its k nearest neighbours in joint space (continuous joints measured the short way round
±π); an edge is kept when its straight segment is collision-free at the given motion resolution. The
label of vertex v for goal m is the shortest roadmap path length (rad, wrapped joint-space Euclidean)
from v to goal vertex m, inf where v cannot reach it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from service.collision import MotionResolution, check_motions_validated
from service.collision.motion import ConfigurationChecker
from service.roadmap.neighbours import (
    candidate_edges,
    sample_free_vertices,
    wrapped_differences,
)
from service.robots import RobotModel
from training.dataset.goals import GoalPreference, draw_goal_indices
from training.dataset.labels import WorkspaceLabels


@dataclass(frozen=True)
class PRMLabelOptions:
    """Roadmap size and connection rule; the paper uses 20,000 vertices and 500 goals for the Gen3.

    vertices: collision-free roadmap vertices to collect.
    goals: distinct goal vertices (Dijkstra sources), at most ``vertices``.
    neighbours: k nearest neighbours (wrapped joint-space distance) tried as edges per vertex.
    max_edge_rad: optional cap (rad) on candidate edge length; None for no cap.
    motion_resolution: resolution of the edge (segment) collision checks.
    max_sampling_rounds: sampling batches allowed before giving up on collecting ``vertices``.
    """

    vertices: int = 5000
    goals: int = 50
    neighbours: int = 12
    max_edge_rad: float | None = None
    motion_resolution: MotionResolution = field(default_factory=MotionResolution)
    max_sampling_rounds: int = 200

    def __post_init__(self) -> None:
        for name in ("vertices", "goals", "neighbours", "max_sampling_rounds"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"PRMLabelOptions.{name} must be an integer >= 1; got {value!r}")
        if self.goals > self.vertices:
            raise ValueError(f"PRMLabelOptions.goals ({self.goals}) must be <= vertices ({self.vertices}): "
                             "goals are distinct roadmap vertices")
        if self.max_edge_rad is not None and not (np.isfinite(self.max_edge_rad) and self.max_edge_rad > 0):
            raise ValueError(f"PRMLabelOptions.max_edge_rad must be a finite number > 0 or None; "
                             f"got {self.max_edge_rad!r}")
        if not isinstance(self.motion_resolution, MotionResolution):
            raise ValueError(f"PRMLabelOptions.motion_resolution must be a MotionResolution; "
                             f"got {type(self.motion_resolution).__name__}")


@dataclass(frozen=True, eq=False)
class PRMRoadmap:
    """A checked roadmap: vertices (V, dof) rad within the limits, candidate edges and the free ones.

    candidate_edges: (C, 2) int64 vertex pairs (i < j, sorted, unique); candidate_costs (C,) their
        wrapped joint-space lengths (rad). edge_free: (C,) bool, the segment is collision-free.
    edges, edge_costs: the free candidate edges (E, 2) and their lengths (E,).
    stats: counts ("candidate_edges", "edges", "collision_checks", "sampled") and "seconds" per stage.
    """

    vertices: np.ndarray
    candidate_edges: np.ndarray
    candidate_costs: np.ndarray
    edge_free: np.ndarray
    stats: dict

    @property
    def edges(self) -> np.ndarray:
        return self.candidate_edges[self.edge_free]

    @property
    def edge_costs(self) -> np.ndarray:
        return self.candidate_costs[self.edge_free]

    def graph(self) -> csr_matrix:
        """The undirected roadmap as a (V, V) csr matrix holding each free edge once (row < column)."""
        edges, count = self.edges, len(self.vertices)
        return csr_matrix((self.edge_costs, (edges[:, 0], edges[:, 1])), shape=(count, count))







def sample_preferred_vertices(robot: RobotModel, checker: ConfigurationChecker, prefer: GoalPreference, count: int,
                              rng: np.random.Generator, batch: int = 8192, max_batches: int = 200) -> np.ndarray:
    """Up to ``count`` collision-free uniform samples (n, dof) that ``prefer`` flags (fewer if ``max_batches``
    batches do not yield them: a region the arm can hardly reach)."""
    kept: list[np.ndarray] = []
    have = 0
    for _ in range(max_batches):
        if have >= count:
            break
        q = robot.sample_configurations(rng, batch)
        q = q[prefer(q)]
        q = q[~checker.check_validated(q)] if len(q) else q
        kept.append(q)
        have += len(q)
    return np.concatenate(kept)[:count] if kept else np.empty((0, robot.dof))


def build_prm(robot: RobotModel, checker: ConfigurationChecker, options: PRMLabelOptions,
              rng: np.random.Generator, seed_vertices: np.ndarray | None = None) -> PRMRoadmap:
    """Sample, connect and check a roadmap for ``robot`` with ``checker`` (built for one workspace).

    ``seed_vertices`` (n, dof), free configurations, take the places of the last n uniform samples (the roadmap
    keeps ``options.vertices`` vertices)."""
    if checker.robot is not robot and checker.robot.name != robot.name:
        raise ValueError(f"checker is for robot {checker.robot.name!r}, expected {robot.name!r}")
    seconds = {}
    checks_before = checker.checks
    start = time.perf_counter()
    vertices, sampled = sample_free_vertices(robot, checker, options.vertices, options.max_sampling_rounds, rng)
    if seed_vertices is not None and len(seed_vertices):
        vertices[len(vertices) - len(seed_vertices):] = seed_vertices[:len(vertices)]
    seconds["sampling"] = time.perf_counter() - start

    start = time.perf_counter()
    pairs, costs = candidate_edges(robot, vertices, options.neighbours, options.max_edge_rad)
    seconds["knn"] = time.perf_counter() - start

    start = time.perf_counter()
    q_from = vertices[pairs[:, 0]]
    q_to = q_from + wrapped_differences(robot, q_from, vertices[pairs[:, 1]])  # unwrapped: crosses ±π
    free = ~check_motions_validated(checker, q_from, q_to, options.motion_resolution)
    seconds["edge_checks"] = time.perf_counter() - start
    stats = {"candidate_edges": len(pairs), "edges": int(free.sum()),
             "collision_checks": int(checker.checks - checks_before), "sampled": int(sampled), "seconds": seconds}
    return PRMRoadmap(vertices=vertices, candidate_edges=pairs, candidate_costs=costs, edge_free=free, stats=stats)


PREFERRED_VERTEX_FACTOR = 4
"""Roadmap vertices drawn in the preferred regions per preferred goal: the goals and vertices around them."""


def label_roadmap(roadmap: PRMRoadmap, goal_indices: np.ndarray) -> np.ndarray:
    """Shortest roadmap path lengths (M, V) float32 from each goal vertex to every vertex, inf if unreachable."""
    return dijkstra(roadmap.graph(), directed=False, indices=goal_indices).astype(np.float32)


def label_prm(robot: RobotModel, checker: ConfigurationChecker, options: PRMLabelOptions,
              rng: np.random.Generator, prefer: GoalPreference | None = None,
              preferred_share: float = 0.0) -> WorkspaceLabels:
    """PRM cost-to-go labels for the workspace ``checker`` was built for; deterministic given ``rng``.

    Builds the roadmap (see build_prm; with a preference, PREFERRED_VERTEX_FACTOR x the preferred goal count of
    its vertices are drawn among the configurations ``prefer`` flags), draws ``options.goals`` distinct goal
    vertices uniformly with ``rng`` (``preferred_share`` of them among the vertices ``prefer`` flags when given)
    and runs Dijkstra from each. Raises ValueError on inconsistent options or when sampling fails.
    """
    seeds = None
    if prefer is not None and preferred_share > 0.0:  # uniform vertices rarely land in a passage: add some there
        seeds = sample_preferred_vertices(robot, checker, prefer, PREFERRED_VERTEX_FACTOR * round(
            preferred_share * options.goals), rng)
    roadmap = build_prm(robot, checker, options, rng, seeds)
    preferred = None if prefer is None or preferred_share == 0.0 else prefer(roadmap.vertices)
    goal_indices, preferred_goals = draw_goal_indices(np.arange(len(roadmap.vertices)), options.goals, rng,
                                                      preferred, preferred_share)
    roadmap.stats["preferred_goals"] = preferred_goals
    start = time.perf_counter()
    costs = label_roadmap(roadmap, goal_indices)
    roadmap.stats["seconds"]["dijkstra"] = time.perf_counter() - start
    return WorkspaceLabels(configurations=roadmap.vertices, grid_shape=None,
                           free=np.ones(len(roadmap.vertices), dtype=bool), goal_indices=goal_indices,
                           costs=costs, stats=roadmap.stats)
