"""A robot's geometry placed in the world at configurations: bounding-capsule end points and tool points."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from service.robots.model import RobotModel


def capsules_in_world(rotations: np.ndarray, positions: np.ndarray, a_local_m: np.ndarray,
                      b_local_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World end points a, b (B, C, 3) m of capsules C whose end points a_local_m, b_local_m (C, 3) are given in
    the frames of their links, at those links' world rotations (B, C, 3, 3) and positions (B, C, 3) m (the
    link frames already picked per capsule: ``rotations[:, link_index]``)."""
    a = np.einsum("bsij,sj->bsi", rotations, a_local_m) + positions
    b = np.einsum("bsij,sj->bsi", rotations, b_local_m) + positions
    return a, b


def tool_points(robot: RobotModel, q: np.ndarray, dim: int) -> np.ndarray:
    """Tool point (B, dim) m of ``robot`` at configurations q (B, dof) rad: the last link frame's origin (the
    point the scene families' goal regions are about)."""
    return robot.chain.link_poses(q)[:, -1, :dim, 3]
