"""Stage 3: repair, from waypoints of the validated descent prefix to the goal: the robot's roadmap first where it
ships one (``roadmap_repair``), then RRT-Connect (``sampling``) until the deadline, each found path validated with
FCL (a path that fails is dropped: the fast checker the repairers use is conservative, so this is rare)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from service.collision.motion import MotionResolution
from service.planner.roadmap_repair import wait_budget_s
from service.planner.sampling import SamplingPlanner
from service.planner.scene import PlanningScene
from service.planner.stages import InvalidPlanOptionsError, Stage, StageTimings
from service.planner.validation import first_invalid_edge


@dataclass(frozen=True)
class RepairOptions:
    """attempts: RRT-Connect rounds when a repaired path fails FCL; roots: descent waypoints (start and end among
    them, evenly spaced) that root the repair's start tree; finish_reserve_s: of the deadline, kept back from the
    repair for validation and smoothing (at most a fifth of the plan's timeout)."""

    attempts: int = 3
    roots: int = 16
    finish_reserve_s: float = 0.05

    def __post_init__(self) -> None:
        if self.attempts < 1 or self.roots < 1:
            raise InvalidPlanOptionsError(f"repair attempts and roots must be >= 1; got {self.attempts}, "
                                          f"{self.roots}")
        if self.finish_reserve_s < 0:
            raise InvalidPlanOptionsError(f"repair finish_reserve_s must be >= 0 s; got {self.finish_reserve_s!r}")

    def root_indices(self, prefix_length: int) -> np.ndarray:
        """Which rows of a prefix of ``prefix_length`` rows root the repair (at most ``roots``, the ends among
        them)."""
        return np.unique(np.linspace(0, prefix_length - 1, min(prefix_length, self.roots)).round().astype(int))


@dataclass(frozen=True)
class RepairResult:
    """``waypoints`` (T, dof) rad: an FCL-validated path from ``origins[root]`` to the goal (None: none found);
    ``searched``: whether a repairer got time to search at all; ``repairer``: "roadmap" or "rrtconnect"."""

    waypoints: np.ndarray | None
    root: int = 0
    searched: bool = False
    repairer: str = ""


def repair(scene: PlanningScene, rrtconnect: Callable[[], SamplingPlanner], origins: np.ndarray, goal: np.ndarray,
           deadline: float, options: RepairOptions, validation: MotionResolution, timeout_ms: float,
           timings: StageTimings, stop: Callable[[], bool] | None = None) -> RepairResult:
    """A path from one of ``origins`` (k, dof; possibly unwrapped) to ``goal`` (dof,), shifted to stay continuous
    with its origin on continuous joints, before ``deadline`` (perf_counter s) less the finish reserve.
    ``rrtconnect()`` gives the scene's RRT-Connect planner (built on first use); search time goes to ``repair``
    and FCL time to ``validate`` in ``timings``. Raises ValidationDeadline when a found path cannot be validated
    in time."""
    robot = scene.robot
    wrapped = origins.copy()
    cont = np.asarray(robot.continuous_joints, dtype=bool)
    wrapped[:, cont] = np.mod(origins[:, cont] + np.pi, 2 * np.pi) - np.pi
    wrapped = np.clip(wrapped, robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1])
    shift = origins - wrapped
    reserve = min(options.finish_reserve_s, 0.2 * timeout_ms / 1e3)
    searched = False

    def stopped() -> bool:
        return stop is not None and stop()

    def validated(root: int, path: np.ndarray) -> np.ndarray | None:
        path = path + shift[root]
        path[0] = origins[root]
        with timings.timed(Stage.VALIDATE):
            bad = first_invalid_edge(scene, path, validation, deadline, stop)
        return path if bad is None else None

    if scene.roadmap is not None and deadline - time.perf_counter() > reserve and not stopped():
        searched = True
        with timings.timed(Stage.REPAIR):
            found = scene.roadmap.solve(wrapped, goal, wait_budget_s(deadline - reserve))
        if found is not None:
            path = validated(*found)
            if path is not None:
                return RepairResult(path, found[0], True, "roadmap")
    for _ in range(options.attempts):
        remaining = deadline - time.perf_counter() - reserve
        if remaining <= 0 or stopped():
            break
        searched = True
        with timings.timed(Stage.REPAIR):
            found = rrtconnect().solve_from_any(wrapped, goal, remaining, stop)
        if found is None:
            break
        path = validated(*found)
        if path is not None:
            return RepairResult(path, found[0], True, "rrtconnect")
    return RepairResult(None, searched=searched)
