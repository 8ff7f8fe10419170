"""Motion (edge) checks: is the straight joint-space segment between two configurations free?

A segment q_from -> q_to is checked at configurations from one end to the other (both included) so
that no point of the robot's collision geometry moves more than ``max_link_displacement_m`` between
consecutive checks (bounded by the robot's per-joint lever arms: displacement <= sum_j lever_j |dq_j|),
and no joint more than ``max_joint_step_rad`` when given. With the fast checker, steps may be longer
where its clearance bounds certify the whole step free (``MotionResolution.adaptive``, default on).
Continuous joints are interpolated as given (no wrapping); a planner that wraps passes the unwrapped goal.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from service.errors import InvalidConfigurationError
from service.robots import RobotModel

_MAX_CHECKS_PER_BATCH = 65536


class ConfigurationChecker(Protocol):
    """What motion checks need from a collision checker."""

    robot: RobotModel
    batched: bool

    def check_validated(self, q: np.ndarray) -> np.ndarray: ...

    def any_colliding_validated(self, q: np.ndarray) -> bool: ...


@dataclass(frozen=True)
class MotionResolution:
    """Resolution of motion checks: link-point displacement (m) and optional joint step (rad).

    adaptive: where the checker certifies clearance (the fast checker does), step further than the
    resolution across stretches that are certainly free; elsewhere the resolution step applies.
    """

    max_link_displacement_m: float = 0.01
    max_joint_step_rad: float | None = None
    adaptive: bool = True

    def __post_init__(self) -> None:
        if not self.max_link_displacement_m > 0:
            raise ValueError(f"max_link_displacement_m must be > 0; got {self.max_link_displacement_m!r}")
        if self.max_joint_step_rad is not None and not self.max_joint_step_rad > 0:
            raise ValueError(f"max_joint_step_rad must be > 0 or None; got {self.max_joint_step_rad!r}")


def same_steps(a: MotionResolution, b: MotionResolution) -> bool:
    """Whether ``a`` and ``b`` sample a motion at the same steps (``adaptive`` aside): a motion checked free at one
    is checked at the other's resolution too."""
    return a.max_link_displacement_m == b.max_link_displacement_m and a.max_joint_step_rad == b.max_joint_step_rad


def motion_step_counts(robot: RobotModel, q_from: np.ndarray, q_to: np.ndarray,
                       resolution: MotionResolution) -> np.ndarray:
    """Number of sub-steps n (B,) >= 1 per segment, for q_from and q_to (B, dof)."""
    delta = np.abs(q_to - q_from)
    steps = (delta @ robot.joint_lever_arms_m) / resolution.max_link_displacement_m
    if resolution.max_joint_step_rad is not None:
        steps = np.maximum(steps, delta.max(axis=1) / resolution.max_joint_step_rad)
    return np.maximum(np.ceil(steps - 1e-12), 1).astype(np.intp)


def interpolate_motions(q_from: np.ndarray, q_to: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All checked configurations (T, dof) of the segments and the segment index (T,) of each.

    Segment k contributes counts[k] + 1 configurations at t = 0, 1/n, ..., 1.
    """
    per_segment = counts + 1
    segment = np.repeat(np.arange(len(counts)), per_segment)
    starts = np.cumsum(per_segment) - per_segment
    t = (np.arange(per_segment.sum()) - starts[segment]) / counts[segment]
    configurations = q_from[segment] + (q_to - q_from)[segment] * t[:, None]
    return configurations, segment


def check_motions(checker: ConfigurationChecker, q_from, q_to,
                  resolution: MotionResolution | None = None) -> np.ndarray:
    """Colliding flags (B,) for the segments q_from[k] -> q_to[k], both (B, dof), validated first."""
    robot = checker.robot
    q_from = robot.validate_configurations(q_from, "motion start configurations")
    q_to = robot.validate_configurations(q_to, "motion end configurations")
    if q_from.shape != q_to.shape:
        raise InvalidConfigurationError(f"motion start and end configurations must have the same shape; got "
                                        f"{q_from.shape} and {q_to.shape}")
    return check_motions_validated(checker, q_from, q_to, resolution)


def check_motions_validated(checker: ConfigurationChecker, q_from: np.ndarray, q_to: np.ndarray,
                            resolution: MotionResolution | None = None) -> np.ndarray:
    """Like ``check_motions`` without validation, for inner loops; ends may lie beyond ±π on continuous
    joints (an unwrapped segment across the ±π seam), since forward kinematics is periodic there."""
    resolution = resolution or MotionResolution()
    counts = motion_step_counts(checker.robot, q_from, q_to, resolution)
    if resolution.adaptive and hasattr(checker, "check_with_free_steps_validated"):
        return _check_motions_adaptive(checker, q_from, q_to, counts)
    colliding = np.zeros(len(counts), dtype=bool)
    if not checker.batched:
        for k in range(len(counts)):
            configurations, _ = interpolate_motions(q_from[k:k + 1], q_to[k:k + 1], counts[k:k + 1])
            colliding[k] = _first_collision_sequential(checker, configurations)
        return colliding
    batch_end = 0
    while batch_end < len(counts):
        batch_start = batch_end
        total = 0
        while batch_end < len(counts) and (total == 0 or total + counts[batch_end] + 1 <= _MAX_CHECKS_PER_BATCH):
            total += counts[batch_end] + 1
            batch_end += 1
        part = slice(batch_start, batch_end)
        configurations, segment = interpolate_motions(q_from[part], q_to[part], counts[part])
        hits = checker.check_validated(configurations)
        colliding[batch_start + segment[hits]] = True
    return colliding


def _check_motions_adaptive(checker, q_from: np.ndarray, q_to: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """March every segment from t = 0 to 1; each step is the larger of the fixed resolution step (1 / counts) and
    the checker's certified free step at the current configuration; a segment stops at its first collision.
    Compiled (one segment at a time) where the checker is, else ``_check_motions_reference``."""
    if getattr(checker, "compiled", False):
        return checker.adaptive_motions_validated(q_from, q_to, 1.0 / counts)[0]
    return _check_motions_reference(checker, q_from, q_to, counts)


def _check_motions_reference(checker, q_from: np.ndarray, q_to: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Numpy reference of ``check_kernels.adaptive_motions``: every segment marched at once, batched."""
    delta = q_to - q_from
    speed = np.abs(delta)
    min_step = 1.0 / counts
    t = np.zeros(len(counts))
    colliding = np.zeros(len(counts), dtype=bool)
    active = np.arange(len(counts))
    while active.size:
        current = q_from[active] + delta[active] * t[active, None]
        hit, free = checker.check_with_free_steps_validated(current, speed[active])
        colliding[active[hit]] = True
        finished = hit | (t[active] >= 1.0)
        t[active] = np.minimum(t[active] + np.maximum(free, min_step[active]), 1.0)
        active = active[~finished]
    return colliding


def first_colliding_motion(checker, q_from: np.ndarray, q_to: np.ndarray, resolution: MotionResolution) -> int | None:
    """Index of the first colliding segment q_from[k] -> q_to[k] (both (B, dof), validated), or None. Where the checker
    is compiled and ``resolution`` adaptive, the compiled march checks the segments in order and stops there; else
    every configuration at the resolution is checked in one batch."""
    return _first_motion(checker, q_from, q_to, resolution, want_free=False)


def first_free_motion(checker, q_from: np.ndarray, q_to: np.ndarray, resolution: MotionResolution) -> int | None:
    """Index of the first free segment q_from[k] -> q_to[k] (both (B, dof), validated), or None (checked as in
    ``first_colliding_motion``)."""
    return _first_motion(checker, q_from, q_to, resolution, want_free=True)


def _first_motion(checker, q_from, q_to, resolution, want_free: bool) -> int | None:
    if resolution.adaptive and getattr(checker, "compiled", False):
        counts = motion_step_counts(checker.robot, q_from, q_to, resolution)
        colliding, marched = checker.adaptive_motions_validated(q_from, q_to, 1.0 / counts, 2 if want_free else 1)
        found = ~colliding[:marched] if want_free else colliding[:marched]
    else:  # one batch at the resolution: the numpy march's call per step costs more than it saves here
        colliding = check_motions_validated(checker, q_from, q_to, replace(resolution, adaptive=False))
        found = ~colliding if want_free else colliding
    return int(np.argmax(found)) if found.any() else None


def march_path_reference(checker, waypoints: np.ndarray, min_step: np.ndarray, edge: int, t: float,
                         budget: int) -> tuple[bool, int, float]:
    """Numpy reference of ``check_kernels.march_path`` (``FastCollisionChecker.march_path_validated``): the edges
    waypoints[e] -> waypoints[e + 1] marched in order from (edge, t), one configuration at a time."""
    evaluated, edges = 0, len(waypoints) - 1
    while edge < edges:
        if evaluated >= budget:
            return False, edge, t
        delta = waypoints[edge + 1] - waypoints[edge]
        while True:
            hit, free = checker.check_with_free_steps_validated((waypoints[edge] + delta * t)[None],
                                                                np.abs(delta)[None])
            evaluated += 1
            if hit[0]:
                return True, edge, t
            if t >= 1.0:
                break
            t = min(t + max(float(free[0]), float(min_step[edge])), 1.0)
        edge, t = edge + 1, 0.0
    return False, edges, 0.0


def check_motion(checker: ConfigurationChecker, q_from, q_to, resolution: MotionResolution | None = None) -> bool:
    """Whether the single segment q_from -> q_to, each (dof,), collides."""
    robot = checker.robot
    start = robot.validate_configuration(q_from, "motion start configuration")
    end = robot.validate_configuration(q_to, "motion end configuration")
    return bool(check_motions(checker, start[None], end[None], resolution)[0])


def _first_collision_sequential(checker: ConfigurationChecker, configurations: np.ndarray) -> bool:
    """Check in bisection order (ends, middle, quarters, ...) and stop at the first collision."""
    return checker.any_colliding_validated(configurations[_bisection_order(len(configurations))])


def _bisection_order(count: int) -> list[int]:
    order, seen = [0, count - 1], {0, count - 1}
    intervals = [(0, count - 1)]
    while intervals:
        next_intervals = []
        for low, high in intervals:
            if high - low > 1:
                middle = (low + high) // 2
                if middle not in seen:
                    seen.add(middle)
                    order.append(middle)
                next_intervals += [(low, middle), (middle, high)]
        intervals = next_intervals
    return [i for i in dict.fromkeys(order) if 0 <= i < count]
