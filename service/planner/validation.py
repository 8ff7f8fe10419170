"""Stage 2: every edge of a path checked at the validation resolution, with FCL's answer at every configuration.

The fast checker is asked first: a configuration it calls free is free under FCL (its bounds are conservative:
tests/service/collision/test_fast_vs_fcl.py, ``c2g-bench robot-check``), so FCL settles only the configurations it
flags, in path order. Where the checker is compiled, each edge is marched
(``FastCollisionChecker.march_path_validated``): a free configuration's certified step covers a whole stretch of
the edge (every configuration in it is free under the fast checker, hence under FCL), and the march never steps
further than the resolution beyond that, so every configuration FCL did not see lies in a certified stretch.
Elsewhere every configuration at the resolution is checked, in chunks. The scene's check counts say how many
configurations each checker saw. A path none of whose edges is longer than the resolution (a trajectory's samples)
has nothing between its waypoints to march: its waypoints are checked in chunks, each once (a march evaluates both
ends of every edge).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from service.collision.motion import MotionResolution, interpolate_motions, motion_step_counts
from service.planner.scene import PlanningScene

_CONFIGURATIONS_PER_CHUNK = 128  # forward kinematics runs per chunk; the deadline is looked at between chunks
_MARCH_BUDGET = 128  # compiled march evaluations per call; the deadline is looked at between calls
_MARCH_BUDGET_REPORTING = 16  # the same with a listener, which hears of certified edges between calls


class ValidationDeadline(Exception):
    """The deadline passed before every edge was checked; the path must not be returned."""


class ValidationStopped(ValidationDeadline):
    """The caller's stop signal fired before every edge was checked (handled like the deadline)."""


def first_invalid_edge(scene: PlanningScene, waypoints: np.ndarray, resolution: MotionResolution,
                       deadline: float | None = None, stop: Callable[[], bool] | None = None,
                       on_certified: Callable[[int], None] | None = None,
                       certified: np.ndarray | None = None) -> int | None:
    """Index k of the first edge waypoints[k] -> waypoints[k + 1] (waypoints (T, dof), rad) that collides under
    FCL, else None (FCL asked only where the fast checker flags a configuration, see the module docstring).

    Every edge is checked at ``resolution`` (its adaptive flag does not apply: see the module docstring), from
    the start of the path to its end, so the prefix before k is certified; a waypoint shared by two edges is
    checked once. Raises ValidationDeadline when ``deadline`` (perf_counter s) passes first, ValidationStopped
    when ``stop()`` turns true first (both are looked at between chunks). ``on_certified(n)`` is called (n never
    decreasing) whenever a chunk has certified edges 0 .. n - 1 in full (waypoints[:n + 1] are then FCL-valid).

    ``certified`` (E,) bool marks edges already found free by this scene's fast checker at this resolution, each
    checked as a whole edge from its first waypoint to its last (the descent's steps, the shortcut's straight
    motions): every configuration the check here would sample was settled there, free under the fast checker and so
    under FCL, so those edges are not checked again.
    """
    if len(waypoints) < 2:
        return None
    if certified is not None:
        return _first_invalid_uncertified(scene, waypoints, resolution, deadline, stop, on_certified,
                                          np.asarray(certified, dtype=bool))
    counts = motion_step_counts(scene.robot, waypoints[:-1], waypoints[1:], resolution)
    if scene.fast.compiled and counts.max() > 1:
        return _first_invalid_edge_marched(scene, np.ascontiguousarray(waypoints, dtype=float), 1.0 / counts,
                                           deadline, stop, on_certified)
    configurations, segment = interpolate_motions(waypoints[:-1], waypoints[1:], counts)
    shared = np.r_[False, segment[1:] != segment[:-1]]  # an edge's first configuration ends the edge before it
    configurations, segment = configurations[~shared], segment[~shared]
    for begin in range(0, len(configurations), _CONFIGURATIONS_PER_CHUNK):
        if stop is not None and stop():
            raise ValidationStopped(f"stopped by the caller after validating {segment[begin]} of "
                                    f"{len(waypoints) - 1} edges")
        if deadline is not None and time.perf_counter() > deadline:
            raise ValidationDeadline(f"validated {segment[begin]} of {len(waypoints) - 1} edges before the deadline")
        end = begin + _CONFIGURATIONS_PER_CHUNK
        chunk = configurations[begin:end]
        flagged = np.flatnonzero(scene.fast.check_validated(chunk))
        hit = scene.exact.first_colliding_validated(chunk[flagged]) if flagged.size else None
        if hit is not None:
            return int(segment[begin + flagged[hit]])
        if on_certified is not None:  # edges before the one at ``end`` passed in full
            certified = len(waypoints) - 1 if end >= len(configurations) else int(segment[end])
            if certified > 0:
                on_certified(certified)
    return None


def motion_free(scene: PlanningScene, q_from: np.ndarray, q_to: np.ndarray, resolution: MotionResolution) -> bool:
    """``first_invalid_edge(scene, np.stack([q_from, q_to]), resolution) is None`` for one motion (both (dof,)
    float64, validated), in one compiled call per configuration the fast checker flags where it is compiled
    (a sampling planner asks this tens of thousands of times per solve)."""
    if not scene.fast.compiled:
        return first_invalid_edge(scene, np.stack([q_from, q_to]), resolution) is None
    t = 0.0
    while True:
        flagged, t, step = scene.fast.march_motion_validated(q_from, q_to, t, resolution)
        if not flagged:
            return True
        if scene.exact.check_validated((q_from + (q_to - q_from) * t)[None])[0]:
            return False
        if t >= 1.0:
            return True
        t = min(t + step, 1.0)


def _first_invalid_uncertified(scene: PlanningScene, waypoints: np.ndarray, resolution: MotionResolution,
                               deadline: float | None, stop: Callable[[], bool] | None,
                               on_certified: Callable[[int], None] | None, certified: np.ndarray) -> int | None:
    """``first_invalid_edge`` over the runs of edges not marked ``certified`` (E,), in path order."""
    edges = len(waypoints) - 1
    if certified.shape != (edges,):
        raise ValueError(f"certified must hold one flag per edge ({edges}); got shape {certified.shape}")
    begin = 0
    while begin < edges:
        if certified[begin]:
            begin += 1
            continue
        end = begin + 1
        while end < edges and not certified[end]:
            end += 1
        if on_certified is not None and begin > 0:
            on_certified(begin)
        offset = begin
        report = None if on_certified is None else (lambda n, offset=offset: on_certified(offset + n))
        bad = first_invalid_edge(scene, waypoints[begin:end + 1], resolution, deadline, stop, report)
        if bad is not None:
            return begin + bad
        begin = end
    if on_certified is not None:
        on_certified(edges)
    return None


def _first_invalid_edge_marched(scene: PlanningScene, waypoints: np.ndarray, min_step: np.ndarray,
                                deadline: float | None, stop: Callable[[], bool] | None,
                                on_certified: Callable[[int], None] | None) -> int | None:
    """``first_invalid_edge`` by the compiled march: min_step (E,) is each edge's resolution step (units of t)."""
    edges = len(waypoints) - 1
    edge, t, reported = 0, 0.0, 0
    budget = _MARCH_BUDGET if on_certified is None else _MARCH_BUDGET_REPORTING
    while edge < edges:
        if stop is not None and stop():
            raise ValidationStopped(f"stopped by the caller after validating {edge} of {edges} edges")
        if deadline is not None and time.perf_counter() > deadline:
            raise ValidationDeadline(f"validated {edge} of {edges} edges before the deadline")
        flagged, edge, t = scene.fast.march_path_validated(waypoints, min_step, edge, t, budget)
        if flagged:
            q = waypoints[edge] + (waypoints[edge + 1] - waypoints[edge]) * t
            if scene.exact.check_validated(q[None])[0]:
                return edge
            if t < 1.0:  # free under FCL: on to the next configuration at the resolution
                t = min(t + min_step[edge], 1.0)
            else:  # the edge's end is the next edge's start, which FCL has just seen
                edge += 1
                t = min_step[edge] if edge < edges else 0.0
        if on_certified is not None and edge > reported:
            reported = edge
            on_certified(edge)
    return None
