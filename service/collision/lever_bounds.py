"""Bounds on how fast points and gaps of the robot's collision geometry move per unit joint motion.

A joint rotation moves a point at distance d from the joint's axis *line* by d per radian. Where the
axis is fixed in the point's own link frame (no actuated joint between them) d is computed exactly;
otherwise it is bounded by the chain lengths from the joint origin. For the gap between two links only
the joints between them count, and each may be charged to whichever side is closer to its axis (a
rotation of one side about an axis changes the gap as the inverse rotation of the other side would).
Units: m per rad for revolute joints, m per m for prismatic ones.
"""

from __future__ import annotations

import numpy as np

from service.robots import RobotModel


def _fixed_transform(robot: RobotModel, from_link: int, to_link: int) -> np.ndarray | None:
    """Pose (4, 4) of link ``to_link`` in link ``from_link``'s frame when only fixed joints lie between."""
    transform = np.eye(4)
    for joint in robot.parsed.joints:
        if from_link < joint.child_link_index <= to_link:
            if joint.actuated_index is not None:
                return None
            transform = transform @ joint.origin
    return transform


def _chain_length(robot: RobotModel, after_link: int, up_to_link: int) -> float:
    """Bound on the distance between the frame origins of two links along the chain (m)."""
    total = 0.0
    for joint in robot.parsed.joints:
        if after_link < joint.child_link_index <= up_to_link:
            travel = max(abs(joint.lower), abs(joint.upper)) if joint.joint_type == "prismatic" else 0.0
            total += float(np.linalg.norm(joint.origin[:3, 3])) + travel
    return total


def _distance_to_line(points: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    offset = points - origin
    return np.linalg.norm(offset - np.outer(offset @ direction, direction), axis=1)


def point_levers(robot: RobotModel, link_index: np.ndarray, points_local: np.ndarray) -> np.ndarray:
    """(dof, K) bounds on the speed of link-frame points (K, 3) on links (K,) per unit joint motion."""
    joints = robot.parsed.actuated_joints
    levers = np.zeros((len(joints), len(link_index)))
    for row, joint in enumerate(joints):
        if joint.joint_type == "prismatic":
            levers[row] = (link_index >= joint.child_link_index).astype(float)
            continue
        for column, (link, point) in enumerate(zip(link_index, points_local, strict=True)):
            if link < joint.child_link_index:
                continue
            fixed = _fixed_transform(robot, joint.child_link_index, int(link))
            if fixed is not None:  # the axis (through the joint frame origin) is fixed in this link's frame
                in_joint_frame = fixed[:3, :3] @ point + fixed[:3, 3]
                levers[row, column] = _distance_to_line(in_joint_frame[None], np.zeros(3), joint.axis)[0]
            else:
                levers[row, column] = _chain_length(robot, joint.child_link_index, int(link)) + np.linalg.norm(point)
    return levers


def segment_levers(robot: RobotModel, link_index: np.ndarray, a_local: np.ndarray, b_local: np.ndarray) -> np.ndarray:
    """(dof, C) bounds on the speed of any point of segments [a, b] (C, 3) on links (C,).

    Distance to a line is convex along a segment, so the larger end-point bound covers the segment.
    """
    return np.maximum(point_levers(robot, link_index, a_local), point_levers(robot, link_index, b_local))


def _proximal_levers(robot: RobotModel, link: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(dof,) bounds on the speed of segment [a, b] on ``link`` about the axes of later joints."""
    joints = robot.parsed.actuated_joints
    levers = np.full(len(joints), np.inf)
    for row, joint in enumerate(joints):
        if joint.child_link_index <= link or joint.joint_type == "prismatic":
            continue
        parent_fixed = _fixed_transform(robot, link, joint.parent_link_index)
        if parent_fixed is not None:  # axis fixed in this link's frame: exact distance of the end points
            joint_in_link = parent_fixed @ joint.origin
            direction = joint_in_link[:3, :3] @ joint.axis
            levers[row] = _distance_to_line(np.stack([a, b]), joint_in_link[:3, 3], direction).max()
        else:
            levers[row] = _chain_length(robot, link, joint.child_link_index) + max(np.linalg.norm(a),
                                                                                   np.linalg.norm(b))
    return levers


def pair_gap_levers(robot: RobotModel, link_index: np.ndarray, a_local: np.ndarray, b_local: np.ndarray,
                    pairs: np.ndarray) -> np.ndarray:
    """(dof, P) bounds on how fast the gap between the segments of each shape pair (P, 2) can change."""
    distal = segment_levers(robot, link_index, a_local, b_local)
    child = np.array([j.child_link_index for j in robot.parsed.actuated_joints])
    levers = np.zeros((robot.dof, len(pairs)))
    proximal_of: dict[int, np.ndarray] = {}  # per shape: a shape is the near one of many pairs
    for column, (i, j) in enumerate(pairs):
        near, far = (i, j) if link_index[i] < link_index[j] else (j, i)
        between = (child > link_index[near]) & (child <= link_index[far])
        if near not in proximal_of:
            proximal_of[near] = _proximal_levers(robot, int(link_index[near]), a_local[near], b_local[near])
        proximal = proximal_of[near]
        levers[between, column] = np.minimum(distal[between, far], proximal[between])
    return levers
