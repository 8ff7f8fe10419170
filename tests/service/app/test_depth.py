"""Depth back-projection and the self filter: laws on known geometry."""

from __future__ import annotations

import numpy as np

from service.app.depth import SELF_FILTER_PADDING_M, back_project, self_filter
from service.robots import load_robot
from service.robots.spheres import robot_capsules


def test_a_fronto_parallel_plane_back_projects_to_its_depth_in_the_base_frame() -> None:
    depth = np.full((6, 8), 1.5)
    depth[0, 0] = 0.0  # no return
    pose = np.eye(4)
    pose[:3, 3] = [0.1, -0.2, 0.3]
    points = back_project(depth, fx=10.0, fy=20.0, cx=4.0, cy=3.0, base_from_camera=pose)
    assert points.shape == (47, 3)
    np.testing.assert_allclose(points[:, 2], 1.5 + 0.3)
    # pixel (u=4, v=3) is the principal point: on the optical axis
    centre = points[np.argmin(np.linalg.norm(points[:, :2] - [0.1, -0.2], axis=1))]
    np.testing.assert_allclose(centre, [0.1, -0.2, 1.8])
    # one pixel to the right is z / fx further along x
    np.testing.assert_allclose(np.sort(np.unique(points[:, 0].round(9)))[:2] - 0.1, [-4 * 0.15, -3 * 0.15])


def test_rotation_of_the_camera_pose_is_applied() -> None:
    pose = np.eye(4)
    pose[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]  # camera z (forward) along base x
    points = back_project(np.full((1, 1), 2.0), 1.0, 1.0, 0.0, 0.0, pose)
    np.testing.assert_allclose(points, [[2.0, 0.0, 0.0]], atol=1e-12)


def test_self_filter_drops_points_on_the_links_and_keeps_far_ones() -> None:
    robot = load_robot("gen3")
    q = np.array([0.3, 0.5, 0.0, 1.2, 0.0, 0.4, 0.0])
    capsules = robot_capsules(robot)
    rotations, positions = robot.chain.link_frames(q[None])
    links = capsules.link_index
    a = np.einsum("cij,cj->ci", rotations[0, links], capsules.a_local_m) + positions[0, links]
    b = np.einsum("cij,cj->ci", rotations[0, links], capsules.b_local_m) + positions[0, links]
    on_robot = np.concatenate([a, b, (a + b) / 2])
    far = np.array([[3.0, 3.0, 3.0], [-2.0, 1.0, 0.5]])
    kept = self_filter(robot, np.concatenate([on_robot, far]), q)
    np.testing.assert_array_equal(kept, far)
    assert SELF_FILTER_PADDING_M > 0
