"""Depth images to obstacle points (base frame), and MoveIt-style self filtering against the robot's links."""

from __future__ import annotations

import numpy as np

from service.robots import RobotModel
from service.robots.segments import segment_distances
from service.robots.spheres import robot_capsules
from service.robots.world import capsules_in_world

SELF_FILTER_PADDING_M = 0.03
"""Points closer than this to a link's bounding capsule are taken to be the robot itself."""


def back_project(depth_m: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                 base_from_camera: np.ndarray) -> np.ndarray:
    """Points (N, 3) m in the base frame for a depth image (H, W) m (OpenCV pinhole: x right, y down, z forward);
    pixels with depth <= 0 (no return) are skipped."""
    height, width = depth_m.shape
    v, u = np.mgrid[0:height, 0:width]
    valid = depth_m > 0
    z = depth_m[valid]
    camera = np.stack([(u[valid] - cx) * z / fx, (v[valid] - cy) * z / fy, z], axis=1)
    return camera @ base_from_camera[:3, :3].T + base_from_camera[:3, 3]


def self_filter(robot: RobotModel, points_m: np.ndarray, q_rad: np.ndarray,
                padding_m: float = SELF_FILTER_PADDING_M, chunk: int = 65_536) -> np.ndarray:
    """The points (M <= N, 3) farther than ``padding_m`` from every link capsule at configuration q (dof,) rad."""
    capsules = robot_capsules(robot)
    rotations, positions = robot.chain.link_frames(q_rad[None])
    links = capsules.link_index
    a, b = capsules_in_world(rotations[:, links], positions[:, links], capsules.a_local_m, capsules.b_local_m)
    keep = np.ones(len(points_m), dtype=bool)
    for begin in range(0, len(points_m), chunk):
        p = points_m[begin:begin + chunk, None, :]
        distance = segment_distances(p, p, a, b) - capsules.radii_m[None]
        keep[begin:begin + chunk] = (distance > padding_m).all(axis=1)
    return points_m[keep]
