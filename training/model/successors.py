"""Shortest-path successors of label tuples, for the direction loss of ``c2g-train fit``.

For a label tuple (configuration c, goal m) with cost D[m, c] > 0 the successor is a neighbour n on a shortest
path to the goal: D[m, c] = |x_n - x_c| + D[m, n] (to ``TOLERANCE_RAD``: labels are stored as float32). On a
grid the neighbours are the 3^d - 1 adjacent cells; on a roadmap (whose edges are not stored) the
``ROADMAP_NEIGHBOURS`` nearest vertices, which hold the roadmap's own k-nearest edges (a non-edge pair passes
the equality only by coincidence). Along such a step the cost-to-go falls at unit rate, so the loss asks the network for
(f(x_c) - f(x_n)) / |x_n - x_c| = 1: it constrains the slope the descent follows, which the MSE on values
alone does not. The successor is returned unwrapped (x_c + offset * spacing; continuous joints may pass ±π).
"""

from __future__ import annotations

import itertools

import numpy as np

from service.robots import RobotModel
from training.dataset.grid_labels import grid_spacing_rad

TOLERANCE_RAD = 1e-4
ROADMAP_NEIGHBOURS = 24  # twice the labeller's default k: edges were made by k-nearest pairs in either direction


class GridSuccessors:
    """Successor lookup for a robot's grid of ``cells`` per joint (the grid of ``c2g-train dataset --grid``)."""

    def __init__(self, robot: RobotModel, cells: int) -> None:
        self.cells = int(cells)
        self.shape = (self.cells,) * robot.dof
        self.wraps = np.asarray(robot.continuous_joints, dtype=bool)
        self.spacing = grid_spacing_rad(robot, self.cells)
        self.offsets = np.array([d for d in itertools.product((-1, 0, 1), repeat=robot.dof) if any(d)])
        self.lengths = np.linalg.norm(self.offsets * self.spacing, axis=1)  # (3^d - 1,) rad

    def successors(self, configurations: np.ndarray, costs: np.ndarray, goal_numbers: np.ndarray,
                   config_indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Successor configurations (T, dof) rad and step lengths (T,) rad (0 where there is none: q is the goal
        cell) of the tuples (goal_numbers[t], config_indices[t]) of one workspace's labels: configurations
        (V, dof) rad in grid order, costs (M, V)."""
        index = np.stack(np.unravel_index(config_indices, self.shape), axis=1)
        neighbours = index[:, None, :] + self.offsets[None]  # (T, K, dof)
        inside = np.ones(neighbours.shape[:2], dtype=bool)
        for j in range(neighbours.shape[2]):
            if self.wraps[j]:
                neighbours[..., j] %= self.cells
            else:
                inside &= (neighbours[..., j] >= 0) & (neighbours[..., j] < self.cells)
                np.clip(neighbours[..., j], 0, self.cells - 1, out=neighbours[..., j])
        flat = np.ravel_multi_index(tuple(np.moveaxis(neighbours, 2, 0)), self.shape)  # (T, K)
        here = costs[goal_numbers, config_indices].astype(np.float64)
        ahead = costs[goal_numbers[:, None], flat].astype(np.float64)
        on_path = inside & np.isfinite(ahead) & (np.abs(self.lengths + ahead - here[:, None]) <= TOLERANCE_RAD)
        found = on_path.any(axis=1) & (here > 0)
        pick = np.argmax(on_path, axis=1)
        successor = configurations[config_indices] + self.offsets[pick] * self.spacing
        return successor, np.where(found, self.lengths[pick], 0.0)


class RoadmapSuccessors:
    """Successor lookup for roadmap datasets (``c2g-train dataset --prm-vertices``): among the nearest vertices."""

    def __init__(self, robot: RobotModel, neighbours: int = ROADMAP_NEIGHBOURS) -> None:
        self.robot, self.neighbours = robot, int(neighbours)

    def successors(self, configurations: np.ndarray, costs: np.ndarray, goal_numbers: np.ndarray,
                   config_indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """As ``GridSuccessors.successors`` for one workspace's roadmap: configurations (V, dof) rad, costs (M, V)."""
        from service.roadmap.neighbours import periodic_tree, wrapped_differences

        tree, shifted = periodic_tree(self.robot, configurations)
        k = min(self.neighbours + 1, len(configurations))
        unique, inverse = np.unique(config_indices, return_inverse=True)  # T tuples on at most V vertices
        distance, near = tree.query(shifted[unique], k=k)  # (U, k), the vertex itself first
        distance, near = distance[inverse], near[inverse]
        here = costs[goal_numbers, config_indices].astype(np.float64)
        ahead = costs[goal_numbers[:, None], near].astype(np.float64)
        on_path = (near != config_indices[:, None]) & np.isfinite(ahead) & (
            np.abs(distance + ahead - here[:, None]) <= TOLERANCE_RAD)
        found = on_path.any(axis=1) & (here > 0)
        rows, first = np.arange(len(near)), np.argmax(on_path, axis=1)
        origin = configurations[config_indices]
        successor = origin + wrapped_differences(self.robot, origin, configurations[near[rows, first]])  # unwrapped
        return successor, np.where(found, distance[rows, first], 0.0)
