"""Known cases for both checkers, counts, and bad input."""

import numpy as np
import pytest

from service.collision import CollisionOptions, FastCollisionChecker, FCLCollisionChecker
from service.errors import InvalidConfigurationError, InvalidWorkspaceError
from service.robots import load_robot
from service.workspace import Box, Circle, Cylinder, Workspace

CHECKERS = [FastCollisionChecker, FCLCollisionChecker]


def _gen3_end_effector(q):
    robot = load_robot("gen3")
    return robot.forward_kinematics(np.atleast_2d(q))[0, -1, :3, 3]


@pytest.mark.parametrize("checker_type", CHECKERS)
def test_gen3_home_is_free_and_a_box_at_the_wrist_collides(checker_type):
    robot = load_robot("gen3")
    home = np.zeros((1, 7))
    far = Workspace.from_primitives([Box((0.8, 0.8, 0.2), (0.1, 0.1, 0.4))])
    assert not checker_type(robot, far).check(home)[0]
    tip = _gen3_end_effector(home)
    at_wrist = Workspace.from_primitives([Box(tuple(tip - [0, 0, 0.1]), (0.05, 0.05, 0.05))])
    assert checker_type(robot, at_wrist).check(home)[0]


@pytest.mark.parametrize("checker_type", CHECKERS)
def test_a_cylinder_around_the_wrist_collides_and_one_beside_it_does_not(checker_type):
    robot = load_robot("gen3")
    home = np.zeros((1, 7))
    tip = _gen3_end_effector(home)
    around = Workspace.from_primitives([Cylinder(tuple(tip - [0, 0, 0.1]), 0.03, 0.05)])
    assert checker_type(robot, around).check(home)[0]
    beside = Workspace.from_primitives([Cylinder(tuple(tip + [0.3, 0.0, -0.1]), 0.03, 0.05)])
    assert not checker_type(robot, beside).check(home)[0]


@pytest.mark.parametrize("checker_type", CHECKERS)
def test_point_cloud_obstacles_use_the_point_radius(checker_type):
    robot = load_robot("gen3")
    home = np.zeros((1, 7))
    tip = _gen3_end_effector(home)
    # a point 0.05 m beside the bracelet capsule axis (radius 0.045): free with a 1 mm point radius,
    # colliding with a 1 cm one
    point = Workspace.from_points([tip + [0.05, 0.0, -0.03]])
    assert not checker_type(robot, point, CollisionOptions(point_radius_m=0.001)).check(home)[0]
    assert checker_type(robot, point, CollisionOptions(point_radius_m=0.01)).check(home)[0]


@pytest.mark.parametrize("checker_type", CHECKERS)
def test_table_collision(checker_type):
    robot = load_robot("gen3")
    far = Workspace.from_points([[3.0, 3.0, 3.0]])
    reaching_down = np.array([[0.0, 2.2, 0.0, 1.2, 0.0, 0.0, 0.0]])  # shoulder forward, elbow down
    assert _gen3_end_effector(reaching_down)[2] < 0
    assert checker_type(robot, far).check(reaching_down)[0]


@pytest.mark.parametrize("checker_type", CHECKERS)
def test_self_collision_of_folded_arm3(checker_type):
    robot = load_robot("arm3")
    far = Workspace.from_points([[3.0, 3.0, 3.0]])
    # upper arm horizontal, forearm folded back and down onto the column and shoulder
    folded = np.array([[0.0, 1.3, 2.6]])
    assert checker_type(robot, far).check(folded)[0]
    assert not checker_type(robot, far).check(np.array([[0.0, 0.0, 0.0]]))[0]


@pytest.mark.parametrize("checker_type", CHECKERS)
def test_planar2_circles(checker_type):
    robot = load_robot("planar2")
    on_link = Workspace.from_primitives([Circle((0.7, 0.0), 0.05)])
    assert checker_type(robot, on_link).check(np.array([[0.0, 0.0]]))[0]
    assert not checker_type(robot, on_link).check(np.array([[np.pi / 2, 0.0]]))[0]


@pytest.mark.parametrize("checker_type", CHECKERS)
def test_checks_are_counted(checker_type):
    robot = load_robot("planar2")
    checker = checker_type(robot, Workspace.from_primitives([Circle((0.7, 0.0), 0.05)]))
    checker.check(np.zeros((5, 2)))
    checker.check(np.zeros((3, 2)))
    assert checker.checks == 8


@pytest.mark.parametrize("checker_type", CHECKERS)
def test_bad_input(checker_type):
    gen3 = load_robot("gen3")
    cloud_3d = Workspace.from_points([[1.0, 1.0, 1.0]])
    with pytest.raises(InvalidWorkspaceError, match=r"2-D workspace.*\(N, 2\)"):
        checker_type(load_robot("planar2"), cloud_3d)
    with pytest.raises(InvalidWorkspaceError, match=r"3-D workspace"):
        checker_type(gen3, Workspace.from_points([[1.0, 1.0]], dim=2))
    checker = checker_type(gen3, cloud_3d)
    with pytest.raises(InvalidConfigurationError, match=r"shape \(B, 7\)"):
        checker.check(np.zeros((2, 6)))
    with pytest.raises(InvalidConfigurationError, match="finite"):
        checker.check(np.full((1, 7), np.nan))
    with pytest.raises(InvalidConfigurationError, match="joint_2"):
        checker.check(np.array([[0.0, 3.0, 0, 0, 0, 0, 0]]))


@pytest.mark.parametrize("field, value", [("point_radius_m", -0.01), ("grid_resolution_m", 0.0),
                                          ("grid_resolution_2d_m", 2.0), ("sphere_overshoot_m", "1 mm")])
def test_bad_collision_options_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"CollisionOptions.{field} must be a positive length below 1 m"):
        CollisionOptions(**{field: value})


def test_checkers_of_one_robot_share_its_parts_and_answer_as_a_fresh_one():
    """The robot-only parts (spheres, pairs, levers, the kernels' robot tuple) are computed once per robot and
    options; a checker built with them answers exactly as one that computed its own."""
    from service.collision import fast_checker

    robot = load_robot("gen3")
    rng = np.random.default_rng(5)
    first = FastCollisionChecker(robot, Workspace.from_primitives([Box((0.5, 0.1, 0.2), (0.2, 0.2, 0.4))]))
    workspace = Workspace.from_primitives([Box((0.4, -0.3, 0.3), (0.3, 0.1, 0.6), yaw_rad=0.3)])
    second = FastCollisionChecker(robot, workspace)
    assert second.spheres is first.spheres and second._kernel_inputs[0] is first._kernel_inputs[0]
    assert second._levers is first._levers
    other = FastCollisionChecker(robot, workspace, CollisionOptions(sphere_overshoot_m=0.004))
    assert other.spheres is not first.spheres
    limits = robot.joint_limits_rad
    q = robot.validate_configurations(rng.uniform(limits[:, 0], limits[:, 1], size=(2000, 7)))
    speed = np.abs(rng.normal(size=q.shape))
    shared = second.check_with_free_steps_validated(q, speed)
    with fast_checker._PARTS_LOCK:
        saved = dict(fast_checker._PARTS)
        fast_checker._PARTS.clear()
    try:
        fresh = FastCollisionChecker(robot, workspace)
        assert fresh.spheres is not first.spheres
        expected = fresh.check_with_free_steps_validated(q, speed)
    finally:
        with fast_checker._PARTS_LOCK:
            fast_checker._PARTS.update(saved)
    assert shared[0].any() and not shared[0].all()
    np.testing.assert_array_equal(shared[0], expected[0])
    np.testing.assert_array_equal(shared[1], expected[1])
