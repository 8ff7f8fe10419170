"""Joint-space geometry of roadmaps: wrapped differences and distances, free vertex sampling, k-NN edges.

Continuous joints are taken the short way round everywhere; a periodic cKDTree does the wrapping for the
neighbour searches.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from service.collision.motion import ConfigurationChecker
from service.robots import RobotModel

TWO_PI = 2.0 * np.pi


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
    boxsize = np.where(robot.continuous_joints, TWO_PI, 2.0 * (upper - lower) + 1.0)
    shifted = periodic_shift(robot, vertices)
    return cKDTree(shifted, boxsize=boxsize), shifted


def periodic_shift(robot: RobotModel, points: np.ndarray) -> np.ndarray:
    """``points`` (n, dof) rad as ``periodic_tree`` holds them: less the lower limits, continuous joints mod 2π."""
    continuous = robot.continuous_joints
    shifted = points - robot.joint_limits_rad[:, 0]
    shifted[:, continuous] = np.mod(shifted[:, continuous], TWO_PI)
    return shifted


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
