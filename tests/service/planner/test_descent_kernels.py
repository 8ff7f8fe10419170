"""The compiled rollout of the descent takes the numpy reference's steps (float32 tolerance of the model)."""

from __future__ import annotations

import numpy as np

from service.planner.cost_functions import LearnedCost
from service.planner.descent import ROLLOUT_STEPS, Descent
from service.planner.options import DescentOptions


def test_compiled_rollout_equals_the_reference(planar2_scenes) -> None:
    rng = np.random.default_rng(2)
    compared = steps = 0
    for scene in planar2_scenes:
        cost = LearnedCost(scene.runtime, scene.weights)
        descent = Descent(scene, cost, DescentOptions())
        limits = scene.robot.joint_limits_rad
        for _ in range(20):
            q, goal = rng.uniform(limits[:, 0], limits[:, 1], (2, scene.robot.dof))
            best = float(cost.cost(q[None], goal)[0])
            points, costs = descent._rollout(q, goal, best)
            ref_points, ref_costs = descent._rollout_reference(q, goal, best)
            same = min(len(points), len(ref_points))  # a near-tie on the progress test may end one a step early
            assert abs(len(points) - len(ref_points)) <= 1 and len(points) <= ROLLOUT_STEPS
            assert np.allclose(points[:same], ref_points[:same], atol=1e-5)
            assert np.allclose(costs[:same], ref_costs[:same], rtol=1e-5, atol=1e-6)
            assert (np.diff(np.r_[best, costs]) < 0).all()
            compared += len(points) == len(ref_points)
            steps += same
    assert compared >= 55 and steps > 100
