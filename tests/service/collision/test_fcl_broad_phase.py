"""The FCL checker's numpy broad phase (self and table pairs) never changes a verdict of FCL itself; the obstacles'
FCL objects are built on the first check that needs them, once, with the same verdicts."""

from concurrent.futures import ThreadPoolExecutor

import fcl
import numpy as np
import pytest

from service.collision import FCLCollisionChecker
from service.robots import load_robot
from service.scenes import random_workspace
from service.workspace import Workspace


def _fcl_without_broad_phase(checker: FCLCollisionChecker, q: np.ndarray) -> np.ndarray:
    """Every self pair, table link and obstacle handed to FCL, configuration by configuration."""
    rotations, positions, _, _ = checker._poses(q)
    verdicts = np.zeros(len(q), dtype=bool)
    for row in range(len(q)):
        for obj, rotation, position in zip(checker._links, rotations[row], positions[row], strict=True):
            obj.setTransform(fcl.Transform(rotation, position))
        pairs = list(checker._self_pairs)
        if checker._table is not None:
            pairs += [(link, checker._table) for link in checker._table_links]
        hit = any(fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) for a, b in pairs)
        checker._robot_manager.update()
        data = fcl.CollisionData(request=fcl.CollisionRequest())
        checker._obstacle_manager().collide(checker._robot_manager, data, fcl.defaultCollisionCallback)
        verdicts[row] = hit or data.result.is_collision
    return verdicts


@pytest.mark.parametrize("name", ["arm3", "gen3"])
def test_broad_phase_keeps_every_fcl_verdict(name):
    robot = load_robot(name)
    rng = np.random.default_rng(5)
    far_away = Workspace.from_points([[5.0, 5.0, 5.0]])  # isolates self and table collisions
    for workspace in (far_away, random_workspace(name, 3)):
        checker = FCLCollisionChecker(robot, workspace)
        q = robot.sample_configurations(rng, 1500)
        expected = _fcl_without_broad_phase(checker, q)
        assert 0 < expected.sum() < len(q), "the sample should hold both free and colliding configurations"
        np.testing.assert_array_equal(checker.check(q), expected)
        assert checker.any_colliding_validated(q[expected][:1])
        assert not checker.any_colliding_validated(q[~expected][:50])


def test_broad_phase_culls_most_self_and_table_pairs():
    robot = load_robot("gen3")
    checker = FCLCollisionChecker(robot, random_workspace("gen3", 3))
    _, _, self_near, table_near = checker._poses(robot.sample_configurations(np.random.default_rng(2), 500))
    assert self_near.shape == (500, len(checker._self_pairs))
    assert self_near.mean() < 0.2 and table_near.mean() < 0.5


def test_the_obstacle_objects_are_built_on_the_first_check_once_with_the_same_verdicts():
    robot = load_robot("gen3")
    workspace = random_workspace("gen3", 4)
    q = robot.sample_configurations(np.random.default_rng(3), 400)
    eager = FCLCollisionChecker(robot, workspace)
    eager._obstacle_manager()
    expected = eager.check(q)
    lazy = FCLCollisionChecker(robot, workspace)
    assert not lazy.obstacles_built  # creating a workspace's checker costs no obstacle objects
    with ThreadPoolExecutor(4) as pool:  # concurrent first checks build one broad phase between them
        managers = list(pool.map(lambda _: lazy._obstacle_manager(), range(4)))
    assert all(manager is managers[0] for manager in managers) and lazy.obstacles_built
    np.testing.assert_array_equal(lazy.check(q), expected)
    assert 0 < expected.sum() < len(q)
