"""What a plan call returns: status, producing planner, waypoints (T, dof) rad, stage timings (ms), check counts, and
the stage a failed plan ended in; ``failed_plan`` builds every result without a path."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from service.planner.stages import Stage, StageTimings


class PlanStatus(StrEnum):
    SUCCESS = "success"
    START_IN_COLLISION = "start_in_collision"
    GOAL_IN_COLLISION = "goal_in_collision"
    NO_PATH = "no_path"  # every stage ran (the fallback to the deadline) and found none
    TIMEOUT = "timeout"  # the deadline passed before every stage had its turn
    CANCELLED = "cancelled"  # the caller's stop signal fired before a path was finished
    POSE_UNREACHABLE = "pose_unreachable"  # a pose goal that no IK seed reached within its tolerances


class PlannerName(StrEnum):
    C2G = "c2g"  # the learned descent reached the goal
    C2G_RRTCONNECT = "c2g+rrtconnect"  # a descent prefix, then RRT-Connect from where it stopped
    C2G_ROADMAP = "c2g+roadmap"  # a descent prefix, then the robot's roadmap (robots that ship one)
    RRTCONNECT = "rrtconnect"  # the classical planner alone (no model, or use_model=False)
    ROADMAP = "roadmap"  # the robot's roadmap alone (no model, or use_model=False)
    GREEDY = "greedy"  # the no-learning control: descent on joint-space distance to the goal
    NONE = "none"  # no path


@dataclass(frozen=True)
class Trajectory:
    """Time-parameterised path: times (S,) s from 0, positions (S, dof) rad, velocities rad/s, accelerations rad/s²."""

    times_s: np.ndarray
    positions_rad: np.ndarray
    velocities_rad_s: np.ndarray
    accelerations_rad_s2: np.ndarray
    method: str  # "toppra-spline" (smooth, through the waypoints) or "stop-at-waypoints" (exactly on the edges)

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])


@dataclass
class PlanResult:
    """A plan's outcome. ``waypoints`` (T, dof) rad: consecutive rows are straight joint-space motions,
    each checked free with FCL; the first row is the start and the last the goal. Where the path crosses
    the ±π seam of a continuous joint, later rows continue past ±π (the motion is the short one, and the
    last row equals the goal plus a multiple of 2π on that joint). Empty (0, dof) without a path.

    ``segment_planners`` (T - 1,) says which stage produced each edge: "c2g" descent, "roadmap" or "rrtconnect"
    repair, or "shortcut" for a smoothing shortcut that spans edges of both.
    """

    status: PlanStatus
    planner: PlannerName
    waypoints: np.ndarray
    goal_index: int | None
    length_rad: float
    predicted_cost_rad: float | None
    timings_ms: StageTimings = field(default_factory=StageTimings)
    collision_checks: dict[str, int] = field(default_factory=dict)
    segment_planners: tuple[str, ...] = ()
    descent_reached_goal: bool = False
    trajectory: Trajectory | None = None
    message: str = ""
    unsmoothed_length_rad: float | None = None  # the validated path's length before shortcutting
    descent_stops: tuple[str, ...] = ()  # per goal tried: why its descent ended ("goal", "stall", "blocked",
    # "max_steps", "deadline", or "validation": an edge failed FCL); empty without a descent
    failed_stage: Stage | None = None  # where a plan without a path ended (the stage that found none, or was
    # running when the deadline or the stop came); None on success

    @property
    def success(self) -> bool:
        return self.status is PlanStatus.SUCCESS


def failed_plan(status: PlanStatus, stage: Stage, dof: int, message: str,
                timings: StageTimings | None = None) -> PlanResult:
    """A plan without a path (waypoints (0, dof)) that ended in ``stage`` with ``status`` (not SUCCESS)."""
    if status is PlanStatus.SUCCESS:
        raise ValueError("a failed plan needs a failure status")
    return PlanResult(status, PlannerName.NONE, np.zeros((0, dof)), None, 0.0, None,
                      StageTimings() if timings is None else timings, message=message, failed_stage=stage)


def path_length_rad(waypoints: np.ndarray) -> float:
    """Joint-space length Σ ‖q[t+1] - q[t]‖₂ (rad) of waypoints (T, dof)."""
    if len(waypoints) < 2:
        return 0.0
    steps = waypoints[1:] - waypoints[:-1]
    return float(np.sqrt((steps * steps).sum(axis=1)).sum())  # np.linalg.norm's sum of squares, without its overhead
