"""Geometry placed at a configuration: capsule end points and tool points agree with the link poses."""

from __future__ import annotations

import numpy as np
import pytest

from service.robots import load_robot
from service.robots.spheres import robot_capsules
from service.robots.world import capsules_in_world, tool_points


@pytest.mark.parametrize("name", ["planar2", "gen3"])
def test_capsule_ends_are_the_link_poses_applied_to_the_local_ends(name: str) -> None:
    robot = load_robot(name)
    capsules = robot_capsules(robot)
    q = robot.sample_configurations(np.random.default_rng(0), 5)
    rotations, positions = robot.chain.link_frames(q)
    links = capsules.link_index
    a, b = capsules_in_world(rotations[:, links], positions[:, links], capsules.a_local_m, capsules.b_local_m)
    poses = robot.chain.link_poses(q)
    for row in range(len(q)):
        for c, link in enumerate(links):
            for world, local in ((a, capsules.a_local_m), (b, capsules.b_local_m)):
                expected = poses[row, link] @ np.append(local[c], 1.0)
                np.testing.assert_allclose(world[row, c], expected[:3], atol=1e-12)


def test_tool_points_are_the_last_link_origin_in_the_workspace_dimension() -> None:
    robot = load_robot("planar2")
    q = np.array([[0.0, 0.0], [np.pi / 2, 0.0]])
    np.testing.assert_allclose(tool_points(robot, q, 2), robot.chain.link_poses(q)[:, -1, :2, 3])
    assert tool_points(robot, q, 2).shape == (2, 2)
    assert tool_points(load_robot("gen3"), np.zeros((3, 7)), 3).shape == (3, 3)
