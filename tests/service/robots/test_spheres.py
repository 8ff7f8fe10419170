"""The sphere cover of the robot contains every capsule, with bounded overshoot."""

import numpy as np
import pytest

from service.robots import load_robot
from service.robots.spheres import LinkPointTransformer, robot_capsules, robot_spheres


@pytest.mark.parametrize("name", ["planar2", "arm3", "gen3"])
def test_spheres_cover_every_capsule(name):
    robot = load_robot(name)
    capsules = robot_capsules(robot)
    spheres = robot_spheres(capsules, overshoot_m=0.002)
    assert np.all(spheres.radii_m - capsules.radii_m[np.repeat(np.arange(len(capsules.radii_m)),
                  spheres.last_of_capsule - spheres.first_of_capsule + 1)] <= 0.002 + 1e-12)
    rng = np.random.default_rng(0)
    for c, (link, a, b, r) in enumerate(zip(capsules.link_index, capsules.a_local_m, capsules.b_local_m,
                                            capsules.radii_m, strict=True)):
        # random points inside the capsule: a point on the axis plus a random offset of length <= r
        t = rng.uniform(0, 1, (2000, 1))
        direction = rng.normal(size=(2000, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        points = a + (b - a) * t + direction * r * rng.uniform(0, 1, (2000, 1)) ** (1 / 3)
        mine = spheres.link_index == link
        distance = np.linalg.norm(points[:, None] - spheres.centres_local_m[mine][None], axis=-1)
        assert np.all((distance <= spheres.radii_m[mine][None] + 1e-12).any(axis=1)), f"capsule {c}"
        np.testing.assert_allclose(spheres.centres_local_m[spheres.first_of_capsule[c]], a)
        np.testing.assert_allclose(spheres.centres_local_m[spheres.last_of_capsule[c]], b)


def test_link_point_transformer_matches_forward_kinematics():
    robot = load_robot("gen3")
    capsules = robot_capsules(robot)
    spheres = robot_spheres(capsules, overshoot_m=0.002)
    q = robot.sample_configurations(np.random.default_rng(1), 20)
    rotations, positions = robot.chain.link_frames(q)
    world = LinkPointTransformer(spheres.link_index, spheres.centres_local_m)(rotations, positions)
    poses = robot.forward_kinematics(q)
    homogeneous = np.column_stack([spheres.centres_local_m, np.ones(len(spheres.radii_m))])
    expected = np.einsum("bsij,sj->bsi", poses[:, spheres.link_index], homogeneous)[..., :3]
    np.testing.assert_allclose(world, expected, atol=1e-12)
