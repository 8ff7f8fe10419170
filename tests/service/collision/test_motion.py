"""Motion checks: resolution law, detection between free end points, batched = sequential."""

import numpy as np
import pytest

from service.collision import (
    FastCollisionChecker,
    FCLCollisionChecker,
    MotionResolution,
    check_motion,
    check_motions,
    motion_step_counts,
)
from service.collision.motion import interpolate_motions
from service.errors import InvalidConfigurationError
from service.robots import load_robot
from service.robots.spheres import robot_capsules, robot_spheres
from service.scenes import random_workspace
from service.workspace import Circle, Workspace


@pytest.mark.parametrize("name", ["planar2", "arm3", "gen3"])
def test_no_collision_point_moves_more_than_the_resolution_between_checks(name):
    robot = load_robot(name)
    capsules = robot_capsules(robot)
    spheres = robot_spheres(capsules, 0.002)
    per_capsule = spheres.last_of_capsule - spheres.first_of_capsule + 1
    capsule_radius = np.repeat(capsules.radii_m, per_capsule)
    rng = np.random.default_rng(0)
    q_from = robot.sample_configurations(rng, 40)
    q_to = robot.sample_configurations(rng, 40)
    resolution = MotionResolution(max_link_displacement_m=0.01)
    counts = motion_step_counts(robot, q_from, q_to, resolution)
    configurations, segment = interpolate_motions(q_from, q_to, counts)
    poses = robot.forward_kinematics(configurations)
    # points on the capsule axes and on their surfaces along the link frames' +-x, y, z
    offsets = np.concatenate([np.zeros((1, 3)), np.eye(3), -np.eye(3)])
    local = (spheres.centres_local_m[:, None] + offsets[None] * capsule_radius[:, None, None]).reshape(-1, 3)
    link_poses = poses[:, np.repeat(spheres.link_index, len(offsets))]
    world = np.einsum("bsij,sj->bsi", link_poses[..., :3, :3], local) + link_poses[..., :3, 3]
    same_segment = segment[1:] == segment[:-1]
    moved = np.linalg.norm(world[1:] - world[:-1], axis=-1).max(axis=1)[same_segment]
    assert moved.max() <= 0.01 + 1e-12
    np.testing.assert_allclose(configurations[0], q_from[0])
    last_of_first = np.flatnonzero(segment == 0)[-1]
    np.testing.assert_allclose(configurations[last_of_first], q_to[0])


def test_joint_step_option_bounds_joint_motion():
    robot = load_robot("gen3")
    q_from, q_to = np.zeros((1, 7)), np.full((1, 7), 0.5)
    fine = motion_step_counts(robot, q_from, q_to, MotionResolution(1.0, max_joint_step_rad=0.01))
    assert fine[0] == 50


@pytest.mark.parametrize("checker_type", [FastCollisionChecker, FCLCollisionChecker])
def test_obstacle_between_free_end_points_is_found(checker_type):
    robot = load_robot("planar2")
    workspace = Workspace.from_primitives([Circle((0.0, 0.8), 0.05)])
    checker = checker_type(robot, workspace)
    start, end = np.array([0.0, 0.0]), np.array([np.pi, 0.0])
    assert not checker.check(np.stack([start, end])).any()
    assert check_motion(checker, start, end)
    assert not check_motion(checker, start, np.array([-np.pi / 2, 0.0]))


def _segments_from_free_starts(robot, checker, rng, sampled, kept, spread_rad):
    """Up to ``kept`` free starts out of ``sampled`` random ones, each with an end ~spread_rad away."""
    q_from = robot.sample_configurations(rng, sampled)
    q_from = q_from[~checker.check(q_from)][:kept]
    return q_from, np.clip(q_from + rng.normal(0, spread_rad, q_from.shape), *robot.joint_limits_rad.T)


def test_fast_motion_checks_are_conservative_and_match_sequential_fcl():
    robot = load_robot("gen3")
    workspace = random_workspace("gen3", 5)
    fast, exact = FastCollisionChecker(robot, workspace), FCLCollisionChecker(robot, workspace)
    q_from, q_to = _segments_from_free_starts(robot, fast, np.random.default_rng(4), 200, 60, 0.4)
    fast_verdict = check_motions(fast, q_from, q_to)
    exact_verdict = check_motions(exact, q_from, q_to)
    assert 0 < exact_verdict.sum() < len(q_from)
    assert not np.any(exact_verdict & ~fast_verdict)
    single = np.array([check_motion(fast, a, b) for a, b in zip(q_from, q_to, strict=True)])
    np.testing.assert_array_equal(single, fast_verdict)


def test_bad_motion_input():
    robot = load_robot("planar2")
    checker = FastCollisionChecker(robot, Workspace.from_primitives([Circle((0.0, 0.8), 0.05)]))
    with pytest.raises(InvalidConfigurationError, match="same shape"):
        check_motions(checker, np.zeros((2, 2)), np.zeros((3, 2)))
    with pytest.raises(InvalidConfigurationError, match="2 joint values"):
        check_motion(checker, [0.0, 0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="max_link_displacement_m"):
        MotionResolution(max_link_displacement_m=0.0)
    with pytest.raises(ValueError, match="max_joint_step_rad must be > 0 or None"):
        MotionResolution(max_joint_step_rad=-0.1)


def test_adaptive_steps_are_conservative_and_need_fewer_checks():
    robot = load_robot("gen3")
    workspace = random_workspace("gen3", 7)
    fast, exact = FastCollisionChecker(robot, workspace), FCLCollisionChecker(robot, workspace)
    q_from, q_to = _segments_from_free_starts(robot, fast, np.random.default_rng(8), 400, 120, 0.5)
    before = fast.checks
    fixed = check_motions(fast, q_from, q_to, MotionResolution(adaptive=False))
    fixed_checks, before = fast.checks - before, fast.checks
    adaptive = check_motions(fast, q_from, q_to)
    adaptive_checks = fast.checks - before
    fine_truth = check_motions(exact, q_from, q_to, MotionResolution(max_link_displacement_m=0.002))
    assert 0 < fine_truth.sum() < len(q_from)
    assert not np.any(fine_truth & ~adaptive)
    assert not np.any(fine_truth & ~fixed)
    assert adaptive_checks < 0.5 * fixed_checks
