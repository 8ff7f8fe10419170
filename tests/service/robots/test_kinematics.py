"""Laws of the batched forward kinematics: reference poses, agreement with yourdfpy, batching, SO(3), periodicity."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yourdfpy
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from service.robots import BUILTIN_ROBOT_NAMES, load_robot
from service.robots.kinematics import _rotate_about_local_axis, axis_angle_rotations

ROBOTS = BUILTIN_ROBOT_NAMES
FK_ATOL = 1e-9

finite = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False, allow_infinity=False)
angles = st.floats(min_value=-4 * math.pi, max_value=4 * math.pi, allow_nan=False, allow_infinity=False)


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot(request.param)


@pytest.fixture(scope="module")
def reference_urdfs():
    """yourdfpy's own model of every built-in robot (scene graph built, meshes not loaded)."""
    return {name: yourdfpy.URDF.load(str(load_robot(name).urdf_path), build_scene_graph=True, load_meshes=False)
            for name in ROBOTS}


def _gen3_q(**values: float) -> np.ndarray:
    q = np.zeros((1, 7))
    for name, value in values.items():
        q[0, int(name[1:]) - 1] = value
    return q


# ----- reference poses --------------------------------------------------------------------------------------


def test_gen3_end_effector_at_zero_configuration():
    gen3 = load_robot("gen3")
    assert gen3.link_names[-1] == "end_effector_link"
    poses = gen3.forward_kinematics(_gen3_q())
    np.testing.assert_allclose(poses[0, -1, :3, 3], [0.0, -0.02486, 1.18739], atol=1e-4)


def test_gen3_end_effector_with_shoulder_at_quarter_turn():
    poses = load_robot("gen3").forward_kinematics(_gen3_q(q2=math.pi / 2))
    np.testing.assert_allclose(poses[0, -1, :3, 3], [0.90258, -0.02485, 0.28481], atol=1e-4)


def test_gen3_base_yaw_rotates_the_end_effector_about_the_base_z_axis():
    gen3 = load_robot("gen3")
    rest = gen3.forward_kinematics(_gen3_q(q2=math.pi / 2))[0, -1, :3, 3]
    for yaw in (-2.5, -0.4, 1.0, 3.0):
        # joint_1's frame is flipped (rpy = pi, 0, 0), so +q1 turns the arm by -q1 about the base z axis.
        moved = gen3.forward_kinematics(_gen3_q(q1=yaw, q2=math.pi / 2))[0, -1, :3, 3]
        np.testing.assert_allclose(moved, Rotation.from_rotvec([0, 0, -yaw]).apply(rest), atol=1e-9)


def test_planar2_tool_matches_the_two_link_closed_form():
    planar2 = load_robot("planar2")
    q = planar2.sample_configurations(np.random.default_rng(3), 40)
    tool = planar2.forward_kinematics(q)[:, -1]
    expected_x = 0.5 * np.cos(q[:, 0]) + 0.5 * np.cos(q[:, 0] + q[:, 1])
    expected_y = 0.5 * np.sin(q[:, 0]) + 0.5 * np.sin(q[:, 0] + q[:, 1])
    np.testing.assert_allclose(tool[:, 0, 3], expected_x, atol=1e-12)
    np.testing.assert_allclose(tool[:, 1, 3], expected_y, atol=1e-12)
    heading = np.arctan2(tool[:, 1, 0], tool[:, 0, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (heading - q.sum(axis=1)))), 0.0, atol=1e-12)


def test_arm3_points_straight_up_at_zero_and_reaches_sideways_at_quarter_pitch():
    arm3 = load_robot("arm3")
    up = arm3.forward_kinematics(np.zeros((1, 3)))[0, -1, :3, 3]
    np.testing.assert_allclose(up, [0.0, 0.0, 0.1 + 0.4 + 0.35], atol=1e-12)
    # +pitch about y tilts the arm toward +x; the base yaw then swings it about z.
    side = arm3.forward_kinematics(np.array([[math.pi / 2, math.pi / 2, 0.0]]))[0, -1, :3, 3]
    np.testing.assert_allclose(side, [0.0, 0.75, 0.1], atol=1e-12)


# ----- agreement with yourdfpy ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOTS)
def test_forward_kinematics_equals_yourdfpy_for_every_link(name, reference_urdfs):
    model, reference = load_robot(name), reference_urdfs[name]
    root = model.link_names[0]
    q = model.sample_configurations(np.random.default_rng(20240 + len(name)), 50)
    q[0] = 0.0
    q[1] = model.joint_limits_rad[:, 0]
    q[2] = model.joint_limits_rad[:, 1]
    poses = model.forward_kinematics(q)
    for b in range(q.shape[0]):
        reference.update_cfg(dict(zip(model.joint_names, q[b], strict=True)))
        for k, link in enumerate(model.link_names):
            expected = reference.get_transform(frame_to=link, frame_from=root)
            np.testing.assert_allclose(poses[b, k], expected, atol=FK_ATOL, err_msg=f"{name} {link} q={q[b]}")


# ----- batch, shapes, SO(3) -----------------------------------------------------------------------------------


def test_batch_equals_one_by_one(robot):
    q = robot.sample_configurations(np.random.default_rng(5), 32)
    batch = robot.forward_kinematics(q)
    assert batch.shape == (32, len(robot.link_names), 4, 4)
    for b in range(q.shape[0]):
        np.testing.assert_array_equal(robot.forward_kinematics(q[b:b + 1])[0], batch[b])


def test_empty_batch_gives_empty_poses(robot):
    assert robot.forward_kinematics(np.zeros((0, robot.dof))).shape == (0, len(robot.link_names), 4, 4)


def test_root_link_is_the_base_frame(robot):
    poses = robot.forward_kinematics(robot.sample_configurations(np.random.default_rng(6), 10))
    np.testing.assert_array_equal(poses[:, 0], np.broadcast_to(np.eye(4), poses[:, 0].shape))


def test_poses_are_rigid_transforms(robot):
    poses = robot.forward_kinematics(robot.sample_configurations(np.random.default_rng(7), 64))
    rotations = poses[..., :3, :3]
    identity = np.broadcast_to(np.eye(3), rotations.shape)
    np.testing.assert_allclose(rotations.swapaxes(-1, -2) @ rotations, identity, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-12)
    np.testing.assert_array_equal(poses[..., 3, :], np.broadcast_to([0.0, 0.0, 0.0, 1.0], poses[..., 3, :].shape))


def test_revolute_joints_keep_link_origins_at_fixed_distances(robot):
    """A rotation about a joint cannot stretch the chain: |p_child - p_parent| = |joint origin offset|."""
    poses = robot.forward_kinematics(robot.sample_configurations(np.random.default_rng(8), 64))
    for joint in robot.parsed.joints:
        gap = poses[:, joint.child_link_index, :3, 3] - poses[:, joint.parent_link_index, :3, 3]
        np.testing.assert_allclose(np.linalg.norm(gap, axis=1), np.linalg.norm(joint.origin[:3, 3]), atol=1e-12)


def test_forward_kinematics_does_not_modify_its_input(robot):
    q = robot.sample_configurations(np.random.default_rng(9), 4)
    before = q.copy()
    robot.forward_kinematics(q)
    np.testing.assert_array_equal(q, before)


# ----- periodicity and the planar arm -----------------------------------------------------------------------


def test_continuous_joints_are_two_pi_periodic(robot):
    continuous = np.flatnonzero(robot.continuous_joints)
    assert continuous.size > 0
    q = robot.sample_configurations(np.random.default_rng(10), 16)
    base = robot.chain.link_poses(q)
    for j in continuous:
        for turns in (-2, -1, 1, 3):
            shifted = q.copy()
            shifted[:, j] += 2 * math.pi * turns
            np.testing.assert_allclose(robot.chain.link_poses(shifted), base, atol=1e-11)


def test_continuous_joint_range_ends_give_the_same_pose(robot):
    q = robot.sample_configurations(np.random.default_rng(11), 8)
    for j in np.flatnonzero(robot.continuous_joints):
        low, high = q.copy(), q.copy()
        low[:, j], high[:, j] = -math.pi, math.pi
        np.testing.assert_allclose(robot.forward_kinematics(low), robot.forward_kinematics(high), atol=1e-12)


def test_planar2_links_stay_in_the_z0_plane_and_turn_about_z():
    planar2 = load_robot("planar2")
    poses = planar2.forward_kinematics(planar2.sample_configurations(np.random.default_rng(12), 200))
    np.testing.assert_allclose(poses[..., 2, 3], 0.0, atol=1e-15)
    np.testing.assert_allclose(poses[..., :3, 2], np.broadcast_to([0.0, 0.0, 1.0], poses[..., :3, 2].shape),
                               atol=1e-15)
    # The shapes' bounding capsules stay in the plane too (the workspace is 2-D).
    for shape in planar2.shapes:
        a, b, _ = shape.bounding_capsule()
        for end in (a, b):
            world = poses[:, shape.link_index, :3, :3] @ end + poses[:, shape.link_index, :3, 3]
            np.testing.assert_allclose(world[:, 2], 0.0, atol=1e-12)


# ----- rotations --------------------------------------------------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(axis=st.tuples(finite, finite, finite), theta=st.lists(angles, min_size=1, max_size=8))
def test_axis_angle_rotations_match_scipy_rotvec(axis, theta):
    axis = np.asarray(axis)
    norm = np.linalg.norm(axis)
    assume(norm > 1e-3)
    axis = axis / norm
    theta = np.asarray(theta)
    expected = Rotation.from_rotvec(theta[:, None] * axis).as_matrix()
    got = axis_angle_rotations(axis, theta)
    assert got.shape == (theta.size, 3, 3)
    np.testing.assert_allclose(got, expected, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(axis=st.tuples(finite, finite, finite), theta=angles)
def test_axis_angle_rotations_fix_the_axis_and_invert_by_negation(axis, theta):
    axis = np.asarray(axis)
    assume(np.linalg.norm(axis) > 1e-3)
    axis = axis / np.linalg.norm(axis)
    forward, backward = axis_angle_rotations(axis, np.array([theta, -theta]))
    np.testing.assert_allclose(forward @ axis, axis, atol=1e-12)
    np.testing.assert_allclose(forward @ backward, np.eye(3), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(sign=st.sampled_from([1.0, -1.0]), theta=st.lists(angles, min_size=1, max_size=6),
       seed=st.integers(0, 2**32 - 1))
def test_z_axis_fast_path_equals_rodrigues(sign, theta, seed):
    theta = np.asarray(theta)
    frames = Rotation.random(theta.size, random_state=seed).as_matrix()
    axis = np.array([0.0, 0.0, sign])
    fast = _rotate_about_local_axis(frames, axis, theta)
    generic = frames @ axis_angle_rotations(axis, theta)
    np.testing.assert_allclose(fast, generic, atol=1e-12)


def test_minus_z_axis_turns_the_other_way():
    theta = np.array([0.3, -1.2, 2.9])
    frames = np.broadcast_to(np.eye(3), (3, 3, 3)).copy()
    plus = _rotate_about_local_axis(frames, np.array([0.0, 0.0, 1.0]), theta)
    minus = _rotate_about_local_axis(frames, np.array([0.0, 0.0, -1.0]), theta)
    np.testing.assert_allclose(minus, plus.swapaxes(-1, -2), atol=1e-15)
    np.testing.assert_allclose(plus, Rotation.from_rotvec(theta[:, None] * [0, 0, 1]).as_matrix(), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(axis=st.tuples(finite, finite, finite), theta=st.lists(angles, min_size=1, max_size=6),
       seed=st.integers(0, 2**32 - 1))
def test_generic_axes_use_the_rodrigues_product(axis, theta, seed):
    axis = np.asarray(axis)
    assume(np.linalg.norm(axis[:2]) > 1e-3)  # not the ±z fast path
    axis = axis / np.linalg.norm(axis)
    theta = np.asarray(theta)
    frames = Rotation.random(theta.size, random_state=seed).as_matrix()
    expected = frames @ Rotation.from_rotvec(theta[:, None] * axis).as_matrix()
    np.testing.assert_allclose(_rotate_about_local_axis(frames, axis, theta), expected, atol=1e-12)
