"""Pose goals: an end-effector pose becomes a goal set of distinct, FCL-free IK solutions.

``pose_goal_set`` solves IK (``service.robots.inverse_kinematics``, batched damped least squares) from random
seeds and the start, keeps the solutions FCL calls free (workspace, table, self), and drops near-duplicates. The
planner then ranks the set by the learned cost-to-go f(start, g) (``Planner.plan(goals=...)``: best predicted
first, the next ones when planning to it fails), so the solution cheapest to reach in this workspace is chosen
rather than the nearest in joint space.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from service.planner.cost_functions import wrapped_difference
from service.planner.scene import PlanningScene
from service.robots.inverse_kinematics import IKOptions, PoseTarget, solve_ik

MAX_GOALS = 32  # IK solutions handed to the planner at most
DISTINCT_RAD = 0.05  # solutions closer than this on every joint (the short way round) count as one


@dataclass(frozen=True)
class PoseGoalSet:
    """``configurations`` (G, dof) rad: free, distinct IK solutions; ``converged``: IK solutions before the
    collision check; ``colliding``: those FCL refused; ``seeds`` tried; ``ms`` for IK and checks."""

    configurations: np.ndarray
    converged: int
    colliding: int
    seeds: int
    ms: float

    def summary(self) -> str:
        return (f"pose goal: {len(self.configurations)} distinct collision-free IK solutions ({self.converged} of "
                f"{self.seeds} seeds converged, {self.colliding} collided) in {self.ms:.0f} ms")


def _distinct(configurations: np.ndarray, continuous: np.ndarray, limit: int) -> np.ndarray:
    """Indices of configurations (K, dof), in order, each more than DISTINCT_RAD from every earlier one kept."""
    kept: list[int] = []
    for k, q in enumerate(configurations):
        if len(kept) >= limit:
            break
        if not kept or np.abs(wrapped_difference(q, configurations[kept], continuous)).max(axis=1).min() > DISTINCT_RAD:
            kept.append(k)
    return np.array(kept, dtype=int)


def _colliding(scene: PlanningScene, q: np.ndarray) -> np.ndarray:
    """FCL's flags (B,) for configurations q (B, dof): FCL asked only where the compiled fast checker (which never
    calls free what FCL calls colliding) flags one."""
    flags = np.zeros(len(q), dtype=bool)
    if not len(q):
        return flags
    flagged = np.flatnonzero(scene.fast.check_validated(q)) if scene.fast.compiled else np.arange(len(q))
    if flagged.size:
        flags[flagged] = scene.exact.check_validated(q[flagged])
    return flags


def pose_goal_set(scene: PlanningScene, target: PoseTarget, start: np.ndarray, options: IKOptions | None = None,
                  max_goals: int = MAX_GOALS) -> PoseGoalSet:
    """The free goal set for ``target`` (IK seeded with ``start`` (dof,) rad and random configurations)."""
    began = time.perf_counter()
    solutions = solve_ik(scene.robot, target, options, extra_seeds=np.asarray(start, dtype=float)[None])
    found = solutions.configurations
    colliding = _colliding(scene, found)
    free = found[~colliding][np.argsort(solutions.position_errors_m[~colliding], kind="stable")]
    if len(free):
        free = free[_distinct(free, np.asarray(scene.robot.continuous_joints, dtype=bool), max_goals)]
    return PoseGoalSet(free, len(found), int(colliding.sum()), solutions.seeds_tried,
                       (time.perf_counter() - began) * 1e3)
