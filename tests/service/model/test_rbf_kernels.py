"""The compiled one-row cost and gradient (``rbf_kernels``) equal the batched numpy runtime within float32 tolerance,
for every shipped model (continuous and bounded joints), at random configurations and goals; the cost-only row equals
the cost and gradient row's cost to the bit; the rows evaluated together equal the rows one by one within float32
rounding."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from service.model import C2GRuntime
from service.model.rbf_kernels import (
    cost_and_gradient_row,
    cost_and_gradient_row_into,
    cost_row,
    cost_row_into,
    cost_rows_into,
    rbf_terms,
    row_scratch,
    rows_scratch,
)
from service.robots import load_robot
from service.scenes import random_workspace

MODEL_STORE = Path(__file__).resolve().parents[3] / "model_store"
SHIPPED = sorted(p.parent.name for p in MODEL_STORE.glob("*/manifest.json"))


@pytest.mark.parametrize("name", SHIPPED)
def test_row_cost_and_gradient_equal_the_numpy_runtime(name: str) -> None:
    runtime, robot = C2GRuntime.load(MODEL_STORE / name), load_robot(name)
    weights = runtime.encode(random_workspace(name, 4242).points_m)
    rng = np.random.default_rng(6)
    limits = robot.joint_limits_rad
    for _ in range(3):
        goal = rng.uniform(limits[:, 0], limits[:, 1])
        q = rng.uniform(limits[:, 0], limits[:, 1], (64, robot.dof))
        q[:8] += 2 * np.pi * robot.continuous_joints  # beyond ±π on continuous joints, as the descent unwraps
        cost, gradient = runtime.cost_and_gradient(weights, q, goal)
        terms, row_gradient = rbf_terms(runtime, weights, goal), np.empty(robot.dof)
        for k in range(len(q)):
            row_cost = cost_and_gradient_row(q[k], terms, row_gradient)
            assert row_cost == pytest.approx(cost[k], rel=1e-5, abs=1e-6)
            assert np.allclose(row_gradient, gradient[k], rtol=1e-4, atol=1e-5 * np.abs(gradient).max())


@pytest.mark.parametrize("name", SHIPPED)
def test_cost_only_row_is_the_cost_and_gradient_rows_cost_to_the_bit(name: str) -> None:
    """Same forward pass, same float operations in the same order: ``cost_row`` and ``cost_row_into`` (one scratch
    reused across rows and with the gradient row, as the descent does) return exactly ``cost_and_gradient_row``'s
    cost."""
    runtime, robot = C2GRuntime.load(MODEL_STORE / name), load_robot(name)
    rng = np.random.default_rng(7)
    limits = robot.joint_limits_rad
    for seed in (4243, 4244):
        weights = runtime.encode(random_workspace(name, seed).points_m)
        for _ in range(4):
            goal = rng.uniform(limits[:, 0], limits[:, 1])
            terms, gradient = rbf_terms(runtime, weights, goal), np.empty(robot.dof)
            scratch = row_scratch(terms)
            q = rng.uniform(limits[:, 0] - 1.0, limits[:, 1] + 1.0, (100, robot.dof))
            q[:10] += 2 * np.pi * robot.continuous_joints
            q[10] = goal  # at the goal, near the softplus's floor
            for k in range(len(q)):
                expected = cost_and_gradient_row(q[k], terms, gradient)
                assert cost_row(q[k], terms) == expected
                assert cost_row_into(q[k], terms, scratch) == expected
                into_gradient = np.empty(robot.dof)
                assert cost_and_gradient_row_into(q[k], terms, into_gradient, scratch) == expected
                np.testing.assert_array_equal(into_gradient, gradient)


@pytest.mark.parametrize("name", SHIPPED)
def test_rows_evaluated_together_equal_the_rows_one_by_one(name: str) -> None:
    """``cost_rows_into`` over the first ``count`` rows (the rest of ``out`` untouched; a scratch for more rows than
    asked, reused) equals ``cost_row_into`` row by row within float32 rounding (the shared layers sum in another
    order), at random configurations, at the goal and beyond ±π on continuous joints."""
    runtime, robot = C2GRuntime.load(MODEL_STORE / name), load_robot(name)
    rng = np.random.default_rng(8)
    limits = robot.joint_limits_rad
    weights = runtime.encode(random_workspace(name, 4245).points_m)
    for count in (50, 17, 1, 0):
        goal = rng.uniform(limits[:, 0], limits[:, 1])
        terms = rbf_terms(runtime, weights, goal)
        q = rng.uniform(limits[:, 0] - 1.0, limits[:, 1] + 1.0, (50, robot.dof))
        q[:5] += 2 * np.pi * robot.continuous_joints
        q[5] = goal
        out = np.full(50, -1.0)
        cost_rows_into(q, count, terms, rows_scratch(terms, 50), out)
        expected = [cost_row_into(q[k], terms, row_scratch(terms)) for k in range(count)]
        np.testing.assert_allclose(out[:count], expected, rtol=1e-5, atol=1e-6)
        assert (out[count:] == -1.0).all()
