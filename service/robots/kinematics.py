"""Vectorised forward kinematics of a serial chain: (B, dof) configurations -> (B, L, 4, 4) link poses."""

from __future__ import annotations

import numpy as np

from service.robots.urdf_loader import ChainJoint


def axis_angle_rotations(axis: np.ndarray, angles_rad: np.ndarray) -> np.ndarray:
    """Rotations about a fixed unit ``axis`` (3,) by ``angles_rad`` (B,) -> (B, 3, 3) (Rodrigues)."""
    x, y, z = axis
    cross = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    outer = np.outer(axis, axis)
    cos, sin = np.cos(angles_rad)[:, None, None], np.sin(angles_rad)[:, None, None]
    return cos * np.eye(3) + sin * cross + (1.0 - cos) * outer


def _rotate_about_local_axis(frames: np.ndarray, axis: np.ndarray, angles_rad: np.ndarray) -> np.ndarray:
    """frames (B, 3, 3) @ Rot(axis, angles) (B, 3, 3); a column mix when the axis is local ±z."""
    if axis[0] == 0.0 and axis[1] == 0.0:
        cos, sin = np.cos(angles_rad)[:, None], np.sin(angles_rad)[:, None] * np.sign(axis[2])
        x, y = frames[:, :, 0], frames[:, :, 1]
        return np.stack([cos * x + sin * y, cos * y - sin * x, frames[:, :, 2]], axis=2)
    return frames @ axis_angle_rotations(axis, angles_rad)


class KinematicChain:
    """Forward kinematics of the chain ``joints`` (root first) over ``n_links`` links.

    Link 0 is the root (the robot base frame); link ``j.child_link_index`` follows joint ``j``.
    """

    def __init__(self, joints: tuple[ChainJoint, ...], n_links: int, dof: int) -> None:
        self.joints = joints
        self.n_links = n_links
        self.dof = dof

    def link_frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotations (B, L, 3, 3) and positions (B, L, 3) in metres of every link, for q (B, dof).

        ``q`` must already be validated (finite, right shape); see RobotModel.validate_configurations.
        """
        batch = q.shape[0]
        rotations = np.empty((batch, self.n_links, 3, 3))
        positions = np.empty((batch, self.n_links, 3))
        rotations[:, 0] = np.eye(3)
        positions[:, 0] = 0.0
        for joint in self.joints:
            parent_r = rotations[:, joint.parent_link_index]
            parent_p = positions[:, joint.parent_link_index]
            child_p = parent_p + parent_r @ joint.origin[:3, 3]
            child_r = parent_r @ joint.origin[:3, :3]
            if joint.joint_type in ("revolute", "continuous"):
                child_r = _rotate_about_local_axis(child_r, joint.axis, q[:, joint.actuated_index])
            elif joint.joint_type == "prismatic":
                child_p = child_p + (child_r @ joint.axis) * q[:, joint.actuated_index, None]
            rotations[:, joint.child_link_index] = child_r
            positions[:, joint.child_link_index] = child_p
        return rotations, positions

    def link_poses(self, q: np.ndarray) -> np.ndarray:
        """Homogeneous link poses (B, L, 4, 4) in the base frame for q (B, dof)."""
        rotations, positions = self.link_frames(q)
        poses = np.zeros((q.shape[0], self.n_links, 4, 4))
        poses[..., :3, :3] = rotations
        poses[..., :3, 3] = positions
        poses[..., 3, 3] = 1.0
        return poses
