"""Cost-to-go labels for one workspace: the configurations, the goals and the cost matrix."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class WorkspaceLabels:
    """Shortest collision-free path lengths (rad, joint space) from every configuration to M goals.

    configurations: (V, dof) float64, the labelled configurations in rad (grid cells in C order of
        ``grid_shape``, PRM vertices, or a cached roadmap's vertices then the workspace's own goal-region
        vertices for the dynamic-roadmap labeller), each within the robot's joint limits.
    grid_shape: cells per joint for grid labels, None for roadmaps.
    free: (V,) bool, configuration collision-free (in this workspace; a fixed roadmap's colliding vertices
        and padding are False).
    goal_indices: (M,) int64 indices into ``configurations`` (all free).
    costs: (M, V) float32; costs[m, v] is the cost-to-go from configuration v to goal m; inf where v is
        in collision or cannot reach the goal; costs[m, goal_indices[m]] == 0.
    stats: counts and timings (edges, collision checks, seconds per stage).
    """

    configurations: np.ndarray
    grid_shape: tuple[int, ...] | None
    free: np.ndarray
    goal_indices: np.ndarray
    costs: np.ndarray
    stats: dict = field(default_factory=dict)
