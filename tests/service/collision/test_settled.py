"""The settled checker answers as FCL does, asking FCL only where the fast checker flags a collision."""

import numpy as np
import pytest

from service.collision import FastCollisionChecker, FCLCollisionChecker
from service.collision.settled import SettledChecker
from service.robots import load_robot
from service.scenes import random_workspace
from service.workspace import Workspace


@pytest.mark.parametrize("mode", ["primitives", "points"])
@pytest.mark.parametrize("name", ["arm3", "gen3"])
def test_settled_flags_equal_fcls_and_fcl_sees_only_the_flagged(name: str, mode: str) -> None:
    robot = load_robot(name)
    rng = np.random.default_rng(5)
    for seed in range(2):
        workspace = random_workspace(name, seed)
        if mode == "points":
            workspace = Workspace.from_points(workspace.points_m, dim=workspace.dim)
        fast, exact = FastCollisionChecker(robot, workspace), FCLCollisionChecker(robot, workspace)
        settled = SettledChecker(fast, exact)
        q = robot.sample_configurations(rng, 1500)
        expected = exact.check_validated(q)
        flagged = int(fast.check_validated(q).sum())
        np.testing.assert_array_equal(settled.check_validated(q), expected)
        assert settled.settled == flagged < len(q)
        assert 0 < expected.sum() < len(q)  # both answers occur: the comparison means something


def test_any_colliding_stops_at_the_first_confirmed_collision() -> None:
    robot = load_robot("gen3")
    workspace = random_workspace("gen3", 1)
    fast, exact = FastCollisionChecker(robot, workspace), FCLCollisionChecker(robot, workspace)
    q = robot.sample_configurations(np.random.default_rng(2), 400)
    colliding = exact.check_validated(q)
    free, hits = q[~colliding], q[colliding]
    settled = SettledChecker(fast, exact)
    assert not settled.any_colliding_validated(free[:50])
    assert settled.any_colliding_validated(np.concatenate([free[:5], hits[:20]]))
    flagged_free = int(fast.check_validated(free[:50]).sum()) + int(fast.check_validated(free[:5]).sum())
    assert settled.settled == flagged_free + 1  # FCL saw the flagged free ones, then stopped at the first hit
