"""Batched damped-least-squares IK: the laws (converged solutions match the target, stay in the limits), the
Jacobian against finite differences, and refusals that name the link."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from service.robots import load_robot
from service.robots.inverse_kinematics import (
    IKOptions,
    InvalidPoseTargetError,
    PoseTarget,
    _chain_joints,
    _jacobian,
    link_pose,
    solve_ik,
)


@pytest.mark.parametrize(("name", "orientation"), [("planar2", False), ("arm3", False), ("gen3", True)])
def test_solutions_reach_targets_made_by_forward_kinematics(name, orientation):
    robot = load_robot(name)
    link = robot.link_names[-1]
    rng = np.random.default_rng(5)
    for k in range(5):
        q = robot.sample_configurations(rng, 1)[0]
        position, quaternion = link_pose(robot, q, link)
        target = PoseTarget(link, tuple(position), tuple(quaternion) if orientation else None, 1e-3, 1e-2)
        solutions = solve_ik(robot, target, IKOptions(seed=k))
        assert len(solutions.configurations), f"{name} pose {k} not solved"
        lower, upper = robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1]
        assert np.all((solutions.configurations >= lower) & (solutions.configurations <= upper))
        for solution in solutions.configurations:
            reached, reached_quaternion = link_pose(robot, solution, link)
            assert np.linalg.norm(reached - position) <= 1e-3 + 1e-12
            if orientation:
                angle = (Rotation.from_quat(reached_quaternion) * Rotation.from_quat(quaternion).inv()).magnitude()
                assert angle <= 1e-2 + 1e-12


def test_the_jacobian_matches_finite_differences():
    robot = load_robot("gen3")
    index = robot.link_names.index("end_effector_link")
    q = robot.sample_configurations(np.random.default_rng(0), 3)
    rotations, positions = robot.chain.link_frames(q)
    jacobian = _jacobian(robot, _chain_joints(robot, index), rotations, positions, index, True)
    step = 1e-6
    for j in range(robot.dof):
        moved = q.copy()
        moved[:, j] += step
        r2, p2 = robot.chain.link_frames(moved)
        linear = (p2[:, index] - positions[:, index]) / step
        angular = Rotation.from_matrix(r2[:, index] @ np.transpose(rotations[:, index], (0, 2, 1))).as_rotvec() / step
        np.testing.assert_allclose(jacobian[:, :3, j], linear, atol=1e-5)
        np.testing.assert_allclose(jacobian[:, 3:, j], angular, atol=1e-5)


def test_out_of_reach_targets_give_no_solution_and_unknown_links_are_named():
    robot = load_robot("arm3")
    assert len(solve_ik(robot, PoseTarget("tool_link", (5.0, 0.0, 0.5))).configurations) == 0
    with pytest.raises(InvalidPoseTargetError, match=r"unknown link 'hand'.*expected one of: base_link"):
        solve_ik(robot, PoseTarget("hand", (0.3, 0.0, 0.3)))
