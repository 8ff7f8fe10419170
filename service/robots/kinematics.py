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
    """frames (B, 3, 3) @ Rot(axis, angles) -> (B, 3, 3); a column mix when the axis is local ±z."""
    if axis[0] == 0.0 and axis[1] == 0.0:
        cos, sin = np.cos(angles_rad)[:, None], np.sin(angles_rad)[:, None] * np.sign(axis[2])
        x, y = frames[:, :, 0], frames[:, :, 1]
        out = np.empty_like(frames)
        out[:, :, 0] = cos * x + sin * y
        out[:, :, 1] = cos * y - sin * x
        out[:, :, 2] = frames[:, :, 2]
        return out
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
        Products with the constant joint origins run as single BLAS calls over the whole batch.
        """
        batch = q.shape[0]
        rotations = [None] * self.n_links
        positions = [None] * self.n_links
        rotations[0] = np.broadcast_to(np.eye(3), (batch, 3, 3))
        positions[0] = np.zeros((batch, 3))
        for joint in self.joints:
            parent_r = np.ascontiguousarray(rotations[joint.parent_link_index]).reshape(-1, 3)
            child_p = positions[joint.parent_link_index] + (parent_r @ joint.origin[:3, 3]).reshape(batch, 3)
            child_r = (parent_r @ joint.origin[:3, :3]).reshape(batch, 3, 3)
            if joint.joint_type in ("revolute", "continuous"):
                child_r = _rotate_about_local_axis(child_r, joint.axis, q[:, joint.actuated_index])
            elif joint.joint_type == "prismatic":
                child_p = child_p + (child_r @ joint.axis) * q[:, joint.actuated_index, None]
            rotations[joint.child_link_index] = child_r
            positions[joint.child_link_index] = child_p
        return np.stack(rotations, axis=1), np.stack(positions, axis=1)

    def link_poses(self, q: np.ndarray) -> np.ndarray:
        """Homogeneous link poses (B, L, 4, 4) in the base frame for q (B, dof)."""
        rotations, positions = self.link_frames(q)
        poses = np.zeros((q.shape[0], self.n_links, 4, 4))
        poses[..., :3, :3] = rotations
        poses[..., :3, 3] = positions
        poses[..., 3, 3] = 1.0
        return poses
