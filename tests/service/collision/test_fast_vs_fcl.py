"""The fast checker is conservative with respect to FCL and rarely over-cautious.

A smaller version of the acceptance check (the full one, 20 workspaces x 10,000 configurations per
robot, is ``c2g-bench foundation``): random configurations plus configurations bisected to within
0.1 mm of the free/colliding boundary, where disagreements would show first.
"""

import numpy as np
import pytest

from service.collision import FastCollisionChecker, FCLCollisionChecker
from service.robots import load_robot
from service.scenes import random_workspace
from service.workspace import Cylinder, Workspace


def _boundary_configurations(robot, fcl_checker, free, colliding, rng, count):
    """Pairs (free, colliding) bisected in joint space until the link points move < 0.1 mm."""
    pairs = min(count, len(free), len(colliding))
    low = free[rng.choice(len(free), pairs, replace=False)]
    high = colliding[rng.choice(len(colliding), pairs, replace=False)]
    for _ in range(40):
        if (np.abs(high - low) @ robot.joint_lever_arms_m).max() < 1e-4:
            break
        middle = (low + high) / 2
        hit = fcl_checker.check_validated(middle)
        high = np.where(hit[:, None], middle, high)
        low = np.where(hit[:, None], low, middle)
    return np.concatenate([low, high])


def _as_cylinders(workspace: Workspace) -> Workspace:
    """The scene's boxes as upright cylinders of the same centre and height, as wide as each box's shorter side."""
    return Workspace.from_primitives([Cylinder(b.center_m, 0.5 * min(b.size_m[:2]), b.size_m[2])
                                      for b in workspace.primitives])


@pytest.mark.parametrize("mode", ["primitives", "points", "cylinders"])
@pytest.mark.parametrize("name", ["planar2", "arm3", "gen3"])
def test_fast_never_calls_an_fcl_collision_free(name, mode):
    if mode == "cylinders" and name == "planar2":
        pytest.skip("cylinders are 3-D")
    robot = load_robot(name)
    rng = np.random.default_rng(11)
    false_free = false_colliding = fcl_free = 0
    for seed in range(3):
        workspace = random_workspace(name, seed)
        if mode == "points":
            workspace = Workspace.from_points(workspace.points_m, dim=workspace.dim)
        elif mode == "cylinders":
            workspace = _as_cylinders(workspace)
        fast, exact = FastCollisionChecker(robot, workspace), FCLCollisionChecker(robot, workspace)
        q = robot.sample_configurations(rng, 600)
        truth = exact.check(q)
        near = _boundary_configurations(robot, exact, q[~truth], q[truth], rng, 100)
        q_all = np.concatenate([q, near])
        truth_all = np.concatenate([truth, exact.check(near)])
        verdict = fast.check(q_all)
        false_free += int((~verdict & truth_all).sum())
        false_colliding += int((verdict[:600] & ~truth).sum())
        fcl_free += int((~truth).sum())
    assert false_free == 0
    assert fcl_free > 100, "the scenes should leave plenty of free space"
    assert false_colliding / fcl_free <= 0.05


def test_self_and_table_collisions_agree_without_obstacles():
    """Far-away obstacles isolate the self-collision and table checks."""
    robot = load_robot("gen3")
    workspace = Workspace.from_points([[5.0, 5.0, 5.0]])
    fast, exact = FastCollisionChecker(robot, workspace), FCLCollisionChecker(robot, workspace)
    q = robot.sample_configurations(np.random.default_rng(3), 3000)
    truth, verdict = exact.check(q), fast.check(q)
    assert truth.sum() > 100, "random gen3 configurations often hit the table or themselves"
    assert not np.any(truth & ~verdict)
    assert (verdict & ~truth).sum() <= 0.02 * (~truth).sum()
