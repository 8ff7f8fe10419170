"""Shortest-path successors on a grid dataset's C-space grid, for the direction loss of ``c2g-train fit``.

For a label tuple (cell c, goal m) with cost D[m, c] > 0 the successor is a grid neighbour n (one of the
3^d - 1) on a shortest path to the goal: D[m, c] = |x_n - x_c| + D[m, n] (to ``TOLERANCE_RAD``: labels are
stored as float32). Along such a step the cost-to-go falls at unit rate, so the loss asks the network for
(f(x_c) - f(x_n)) / |x_n - x_c| = 1: it constrains the slope the descent follows, which the MSE on values
alone does not. The successor is returned unwrapped (x_c + offset * spacing; continuous joints may pass ±π).
"""

from __future__ import annotations

import itertools

import numpy as np

from service.robots import RobotModel
from training.dataset.grid_labels import grid_spacing_rad

TOLERANCE_RAD = 1e-4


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
