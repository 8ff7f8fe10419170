"""The FCL checker's compiled shape poses and broad phase (``fcl_pose_kernels``) give its numpy reference's answers
(``FCLCollisionChecker._poses_reference``), for every shipped robot, one configuration at a time and in batches."""

from __future__ import annotations

import numpy as np
import pytest

from service.collision import FCLCollisionChecker
from service.robots import load_robot
from service.scenes import random_workspace


@pytest.mark.parametrize("name", ["planar2", "arm3", "gen3"])
def test_shape_poses_and_broad_phase_equal_the_reference(name: str) -> None:
    robot = load_robot(name)
    checker = FCLCollisionChecker(robot, random_workspace(name, 11))
    q = robot.sample_configurations(np.random.default_rng(3), 400)
    compiled, reference = checker._poses(q), checker._poses_reference(q)
    np.testing.assert_allclose(compiled[0], reference[0], rtol=0, atol=1e-12)  # rotations (B, K, 3, 3)
    np.testing.assert_allclose(compiled[1], reference[1], rtol=0, atol=1e-12)  # positions (B, K, 3) m
    np.testing.assert_array_equal(compiled[2], reference[2])  # self pairs handed to FCL (B, P)
    np.testing.assert_array_equal(compiled[3], reference[3])  # table shapes handed to FCL (B, T)
    if name == "gen3":  # the broad phase lets some self pairs through and screens others out
        assert 0 < compiled[2].sum() < compiled[2].size
    if robot.table is not None:
        assert 0 < compiled[3].sum() < compiled[3].size
    one = checker._poses(q[7:8])
    for part, whole in zip(one, compiled, strict=True):
        np.testing.assert_array_equal(part[0], whole[7])
    assert [part.shape[0] for part in checker._poses(q[:0])] == [0, 0, 0, 0]


@pytest.mark.parametrize("name", ["arm3", "gen3"])
def test_fcl_verdicts_are_the_same_with_either_pose_path(name: str) -> None:
    robot = load_robot(name)
    checker = FCLCollisionChecker(robot, random_workspace(name, 12))
    q = robot.sample_configurations(np.random.default_rng(4), 300)
    compiled = checker.check_validated(q)
    checker._poses = checker._poses_reference
    reference = checker.check_validated(q)
    assert 0 < compiled.sum() < len(q)
    np.testing.assert_array_equal(compiled, reference)
