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
from scipy.spatial import cKDTree

from service.collision import MotionResolution, check_motions_validated
from service.collision.motion import ConfigurationChecker
from service.robots import RobotModel
from training.dataset.goals import GoalPreference, draw_goal_indices
from training.dataset.labels import WorkspaceLabels

TWO_PI = 2.0 * np.pi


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


def wrapped_differences(robot: RobotModel, q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
    """q_to - q_from (B, dof), continuous joints taken the short way round, in [-π, π)."""
    delta = np.asarray(q_to, dtype=float) - np.asarray(q_from, dtype=float)
    continuous = robot.continuous_joints
    delta[..., continuous] = np.mod(delta[..., continuous] + np.pi, TWO_PI) - np.pi
    return delta


def wrapped_distances(robot: RobotModel, q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
    """Joint-space Euclidean distances (B,) rad, continuous joints wrapped (see wrapped_differences)."""
    return np.linalg.norm(wrapped_differences(robot, q_from, q_to), axis=-1)


def sample_free_vertices(robot: RobotModel, checker: ConfigurationChecker, count: int, max_rounds: int,
                         rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """The first ``count`` collision-free uniform samples (count, dof) and how many were drawn in all.

    Draws batches of 4x the deficit; raises ValueError when ``max_rounds`` batches do not suffice.
    """
    kept: list[np.ndarray] = []
    have = sampled = 0
    for _ in range(max_rounds):
        batch = robot.sample_configurations(rng, max(4 * (count - have), 16))
        sampled += len(batch)
        free = batch[~checker.check_validated(batch)]
        kept.append(free)
        have += len(free)
        if have >= count:
            return np.concatenate(kept)[:count], sampled
    raise ValueError(f"could not collect {count} collision-free configurations of robot {robot.name!r} in "
                     f"{max_rounds} sampling rounds: {have} of {sampled} samples were free "
                     f"({have / sampled:.3%}); raise max_sampling_rounds, lower vertices, or check the workspace")


def periodic_tree(robot: RobotModel, vertices: np.ndarray) -> tuple[cKDTree, np.ndarray]:
    """A cKDTree whose distances are wrapped joint-space distances, and the shifted points it holds.

    Continuous joints get boxsize 2π; bounded joints, shifted to start at 0, a boxsize beyond twice their range
    so that they never wrap. Query it with ``shifted`` points (``vertices - lower``, continuous ones mod 2π)."""
    lower, upper = robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1]
    continuous = robot.continuous_joints
    shifted = vertices - lower
    shifted[:, continuous] = np.mod(shifted[:, continuous], TWO_PI)
    boxsize = np.where(continuous, TWO_PI, 2.0 * (upper - lower) + 1.0)
    return cKDTree(shifted, boxsize=boxsize), shifted


def candidate_edges(robot: RobotModel, vertices: np.ndarray, neighbours: int,
                    max_edge_rad: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """k-nearest-neighbour pairs (C, 2) int64 (i < j, unique, sorted) and their wrapped lengths (C,).

    A periodic cKDTree (``periodic_tree``) does the wrapping.
    """
    count = len(vertices)
    k = min(neighbours, count - 1)
    if k < 1:
        return np.empty((0, 2), dtype=np.int64), np.empty(0)
    tree, shifted = periodic_tree(robot, vertices)
    bound = np.inf if max_edge_rad is None else max_edge_rad * (1 + 1e-9)
    _, found = tree.query(shifted, k=k + 1, distance_upper_bound=bound)
    rows = np.arange(count)[:, None]
    keep = (found != rows) & (found < count)
    # a duplicate vertex may displace the vertex itself from the k + 1 found; keep only k then
    keep[keep.sum(axis=1) > k, -1] = False
    first = np.broadcast_to(rows, found.shape)[keep]
    second = found[keep]
    pairs = np.unique(np.column_stack([np.minimum(first, second), np.maximum(first, second)]), axis=0)
    pairs = pairs.astype(np.int64)
    costs = wrapped_distances(robot, vertices[pairs[:, 0]], vertices[pairs[:, 1]])
    if max_edge_rad is not None:
        within = costs <= max_edge_rad
        pairs, costs = pairs[within], costs[within]
    return pairs, costs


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
