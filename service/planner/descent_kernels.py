"""Compiled (numba: nopython, nogil, cached) rollout of the descent: model-only gradient steps, one configuration at a
time. The readable reference is ``Descent._rollout_reference``; ``tests/service/planner/test_descent_kernels.py`` holds
the two equal (float32 tolerance of the model's shared layers)."""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from service.model.rbf_kernels import cost_and_gradient_row


@njit(cache=True, nogil=True)
def rollout(q, best, steps, step_rad, lower, upper, goal, continuous, connect_radius, progress_eps, terms):
    """Up to ``steps`` gradient steps of ``step_rad`` (rad, joint-space norm) from q (dof,) along -∂f/∂q, clipped to
    [lower, upper] (dof,), each lowering the predicted cost below the last (by more than ``progress_eps``, from
    ``best``); stops early within ``connect_radius`` (rad) of ``goal`` (dof,; continuous (dof,) joints wrapped).
    Configurations (R, dof) and their costs (R,)."""
    dof = q.shape[0]
    points, costs = np.empty((steps, dof)), np.empty(steps)
    current, gradient, proposal, ahead = q.copy(), np.empty(dof), np.empty(dof), np.empty(dof)
    current_cost = best
    cost_and_gradient_row(current, terms, gradient)
    count = 0
    for _ in range(steps):
        norm = math.sqrt(np.sum(gradient * gradient))
        if norm <= 1e-12:
            break
        for d in range(dof):
            proposal[d] = min(max(current[d] - step_rad * gradient[d] / norm, lower[d]), upper[d])
        proposal_cost = cost_and_gradient_row(proposal, terms, ahead)
        if proposal_cost >= current_cost - progress_eps:
            break
        points[count], costs[count] = proposal, proposal_cost
        count += 1
        current[:], gradient[:], current_cost = proposal, ahead, proposal_cost
        distance = 0.0
        for d in range(dof):
            delta = goal[d] - current[d]
            if continuous[d]:
                delta = (delta + math.pi) % (2 * math.pi) - math.pi
            distance += delta * delta
        if math.sqrt(distance) <= connect_radius:
            break
    return points[:count].copy(), costs[:count].copy()


def warm_up_rollout(robot, runtime) -> float:
    """Run ``rollout`` once with ``runtime``'s model (``robot``'s) on a one-point cloud, so that numba compiles (or
    loads its cache of) it and ``rbf_kernels`` before the first plan; seconds taken."""
    from service.planner.cost_functions import LearnedCost

    began = time.perf_counter()
    weights = runtime.encode(np.full((1, runtime.config.point_dim), 5.0))
    limits = robot.joint_limits_rad
    q, goal = limits.mean(axis=1), limits[:, 0] * 0.5 + limits[:, 1] * 0.5 + 0.1
    continuous = np.asarray(robot.continuous_joints, dtype=bool)
    lower, upper = np.where(continuous, -np.inf, limits[:, 0]), np.where(continuous, np.inf, limits[:, 1])
    terms = LearnedCost(runtime, weights).compiled_terms(goal)
    rollout(q, np.inf, 2, 0.05, lower, upper, goal, continuous, 0.0, 1e-6, terms)
    return time.perf_counter() - began
