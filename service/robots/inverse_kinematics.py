"""Batched inverse kinematics: damped least squares on the robot's own forward kinematics, many seeds at once.

For a link pose target (position m in the base frame, optionally an orientation as a unit quaternion x, y, z, w),
every seed follows dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e, e = [target position − link position; rotation vector of
R_target R_linkᵀ], with the analytic geometric Jacobian J (6 or 3, dof) of the link (joint axes and origins from
the same FK the collision checker uses). Steps are capped at ``max_step_rad`` and kept within the joint limits;
continuous joints are wrapped into [-π, π) at the end. A seed has converged when its position error is within
``position_tolerance_m`` and its orientation error (the rotation angle) within ``orientation_tolerance_rad``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from service.errors import C2GError
from service.robots.model import RobotModel


class InvalidPoseTargetError(C2GError, ValueError):
    """A pose target that names an unknown link or has malformed values."""


@dataclass(frozen=True)
class PoseTarget:
    """A pose of ``link``: ``position_m`` (3,) in the base frame; ``orientation_xyzw`` (4,) unit quaternion, or None
    (position only); tolerances (m, rad) > 0."""

    link: str
    position_m: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float] | None = None
    position_tolerance_m: float = 1e-3
    orientation_tolerance_rad: float = 1e-2


@dataclass(frozen=True)
class IKOptions:
    """seeds: random configurations tried (plus the caller's own seeds); iterations: DLS steps at most;
    enough: stop once this many seeds have converged; patience: drop a seed whose error has not fallen by 1 % for
    this many steps (stuck at a limit or out of reach); damping: λ of the damped least squares; max_step_rad:
    joint-space norm cap per step."""

    seeds: int = 64
    enough: int = 24
    patience: int = 15
    iterations: int = 150
    damping: float = 0.05
    max_step_rad: float = 0.4
    seed: int = 0


@dataclass(frozen=True)
class IKSolutions:
    """Converged configurations (K, dof) rad within the limits, their errors (K,) m and rad, and how many seeds
    were tried in how long (ms)."""

    configurations: np.ndarray
    position_errors_m: np.ndarray
    orientation_errors_rad: np.ndarray
    seeds_tried: int
    ms: float


def link_index(robot: RobotModel, link: str) -> int:
    """The index of ``link`` in ``robot.link_names``; InvalidPoseTargetError lists the valid names otherwise."""
    try:
        return robot.link_names.index(link)
    except ValueError:
        raise InvalidPoseTargetError(f"goal_pose.link: unknown link {link!r} of robot {robot.name!r}; expected one "
                                     f"of: {', '.join(robot.link_names)}") from None


def _chain_joints(robot: RobotModel, target: int) -> list:
    """The actuated joints that move link ``target`` (root first)."""
    by_child = {joint.child_link_index: joint for joint in robot.chain.joints}
    chain, link = [], target
    while link in by_child:
        joint = by_child[link]
        if joint.actuated_index is not None:
            chain.append(joint)
        link = joint.parent_link_index
    return chain[::-1]


def _jacobian(robot: RobotModel, joints: list, rotations: np.ndarray, positions: np.ndarray,
              target: int, with_orientation: bool) -> np.ndarray:
    """Geometric Jacobian (B, 6 or 3, dof) of link ``target``'s origin from link frames (B, L, 3, 3), (B, L, 3)."""
    batch = rotations.shape[0]
    rows = 6 if with_orientation else 3
    jacobian = np.zeros((batch, rows, robot.dof))
    tip = positions[:, target]
    for joint in joints:
        axis = rotations[:, joint.child_link_index] @ joint.axis  # (B, 3) in the base frame
        column = joint.actuated_index
        if joint.joint_type == "prismatic":
            jacobian[:, :3, column] = axis
        else:
            arm = tip - positions[:, joint.child_link_index]
            jacobian[:, 0, column] = axis[:, 1] * arm[:, 2] - axis[:, 2] * arm[:, 1]
            jacobian[:, 1, column] = axis[:, 2] * arm[:, 0] - axis[:, 0] * arm[:, 2]
            jacobian[:, 2, column] = axis[:, 0] * arm[:, 1] - axis[:, 1] * arm[:, 0]
            if with_orientation:
                jacobian[:, 3:, column] = axis
    return jacobian


def _errors(target: PoseTarget, goal_rotation: np.ndarray | None, rotation: np.ndarray,
            position: np.ndarray) -> np.ndarray:
    """Task-space errors (B, 6 or 3): position (m), then the rotation vector (rad) taking the link to the goal."""
    linear = np.asarray(target.position_m) - position
    if goal_rotation is None:
        return linear
    angular = Rotation.from_matrix(goal_rotation @ np.transpose(rotation, (0, 2, 1))).as_rotvec()
    return np.concatenate([linear, angular], axis=1)


def solve_ik(robot: RobotModel, target: PoseTarget, options: IKOptions | None = None,
             extra_seeds: np.ndarray | None = None) -> IKSolutions:
    """Configurations whose ``target.link`` pose matches ``target`` within its tolerances, from ``options.seeds``
    random seeds (drawn with ``options.seed``) and ``extra_seeds`` (k, dof) rad, all solved at once."""
    began = time.perf_counter()
    options = options or IKOptions()
    index = link_index(robot, target.link)
    joints = _chain_joints(robot, index)
    goal_rotation = None if target.orientation_xyzw is None else Rotation.from_quat(target.orientation_xyzw).as_matrix()
    rng = np.random.default_rng(options.seed)
    q = robot.sample_configurations(rng, options.seeds)
    if extra_seeds is not None and len(extra_seeds):
        q = np.concatenate([robot.validate_configurations(extra_seeds, "IK seeds"), q])
    lower, upper = robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1]
    cont = np.asarray(robot.continuous_joints, dtype=bool)
    lower, upper = np.where(cont, -np.inf, lower), np.where(cont, np.inf, upper)
    rows = 3 if goal_rotation is None else 6
    damping = options.damping ** 2 * np.eye(rows)
    active = np.ones(len(q), dtype=bool)
    best = np.full(len(q), np.inf)  # smallest error norm so far, per seed
    since = np.zeros(len(q), dtype=int)  # steps since it last fell by 1 %
    solved = np.zeros(len(q), dtype=bool)
    for _ in range(options.iterations):
        rotations, positions = robot.chain.link_frames(q[active])
        errors = _errors(target, goal_rotation, rotations[:, index], positions[:, index])
        done = _within(target, errors)
        rows_active = np.flatnonzero(active)
        size = np.linalg.norm(errors, axis=1)
        improved = size < 0.99 * best[rows_active]
        best[rows_active] = np.minimum(best[rows_active], size)
        since[rows_active] = np.where(improved, 0, since[rows_active] + 1)
        solved[rows_active[done]] = True
        keep = ~done & (since[rows_active] < options.patience)
        still = rows_active[keep]
        if not len(still) or solved.sum() >= options.enough:
            break
        jacobian = _jacobian(robot, joints, rotations[keep], positions[keep], index, goal_rotation is not None)
        gram = jacobian @ np.transpose(jacobian, (0, 2, 1)) + damping
        step = np.einsum("bij,bi->bj", jacobian, np.linalg.solve(gram, errors[keep][..., None])[..., 0])
        norm = np.linalg.norm(step, axis=1, keepdims=True)
        step *= np.minimum(1.0, options.max_step_rad / np.maximum(norm, 1e-12))
        q[still] = np.clip(q[still] + step, lower, upper)
        active[:] = False
        active[still] = True
    q[:, cont] = np.mod(q[:, cont] + np.pi, 2 * np.pi) - np.pi
    q = np.clip(q, robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1])
    rotations, positions = robot.chain.link_frames(q)
    errors = _errors(target, goal_rotation, rotations[:, index], positions[:, index])
    converged = _within(target, errors)
    position_errors = np.linalg.norm(errors[:, :3], axis=1)
    orientation_errors = np.linalg.norm(errors[:, 3:], axis=1) if rows == 6 else np.zeros(len(q))
    return IKSolutions(q[converged], position_errors[converged], orientation_errors[converged], len(q),
                       (time.perf_counter() - began) * 1e3)


def _within(target: PoseTarget, errors: np.ndarray) -> np.ndarray:
    """Per row of errors (B, 6 or 3): position and orientation errors within the target's tolerances."""
    ok = np.linalg.norm(errors[:, :3], axis=1) <= target.position_tolerance_m
    if errors.shape[1] == 6:
        ok &= np.linalg.norm(errors[:, 3:], axis=1) <= target.orientation_tolerance_rad
    return ok


def link_pose(robot: RobotModel, q: np.ndarray, link: str) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) m and orientation quaternion (4,) x, y, z, w of ``link`` at configuration q (dof,)."""
    rotations, positions = robot.chain.link_frames(robot.validate_configurations(np.asarray(q)[None]))
    index = link_index(robot, link)
    return positions[0, index], Rotation.from_matrix(rotations[0, index]).as_quat()
