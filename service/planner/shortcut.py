"""Stage 4: shortcut smoothing (Geraerts & Overmars, 2007) with the fast checker.

First a greedy pass (from each kept waypoint, jump to the farthest later waypoint reachable by a free straight
motion, found by binary search), then rounds of random shortcuts between points anywhere on the path (interpolated
inside edges), checked in order of the length they save until one is free. A shortcut replaces a sub-path by a
straight segment, so the length never grows. The caller validates the result with FCL. Each edge keeps a label
(which planner produced it): a shortcut across edges of one label keeps it; across several it is labelled
"shortcut".
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from service.collision.motion import MotionResolution, first_free_motion
from service.planner import shortcut_kernels
from service.planner.scene import PlanningScene
from service.planner.stages import InvalidPlanOptionsError
from service.robots import RobotModel
from service.workspace import Workspace

SHORTCUTS_PER_ROUND = shortcut_kernels.SHORTCUTS_PER_ROUND
MERGED_LABEL = "shortcut"
"""Label of a shortcut edge across edges of several labels."""


@dataclass(frozen=True)
class ShortcutOptions:
    """rounds: rounds of SHORTCUTS_PER_ROUND random shortcuts after the greedy pass (>= 0); seed: their draws."""

    rounds: int = 8
    seed: int = 0

    def __post_init__(self) -> None:
        if self.rounds < 0:
            raise InvalidPlanOptionsError(f"smoothing rounds must be >= 0; got {self.rounds}")


@dataclass(frozen=True)
class ShortcutResult:
    """waypoints (T', dof) rad, no longer than the input path, same ends; labels (T' - 1,): each edge's planner;
    certified (T' - 1,) bool: the edge is a straight motion the shortcut checked free as a whole edge at its
    resolution, or an input edge kept whole that the caller marked certified (a piece of a cut input edge is not:
    its own samples were never checked)."""

    waypoints: np.ndarray
    labels: list[str]
    certified: np.ndarray


def _merged(labels: list[str], first: int, stop: int) -> str:
    """Label of a straight edge replacing edges first .. stop - 1."""
    span = set(labels[first:stop])
    return span.pop() if len(span) == 1 else MERGED_LABEL


def _greedy_pass(scene: PlanningScene, waypoints: np.ndarray, labels: list[str], certified: np.ndarray,
                 resolution: MotionResolution, deadline: float,
                 stop: Callable[[], bool] | None = None) -> tuple[np.ndarray, list[str], np.ndarray]:
    """From each kept waypoint, jump as far along the path as a free straight motion reaches: the end is tried
    first, then a binary search between the next waypoint (always reachable: an existing edge) and the end.
    Returns the kept waypoints, their edges' labels and certified flags (see ShortcutResult)."""
    kept, kept_labels, kept_certified = [0], [], []
    i, last = 0, len(waypoints) - 1

    def free(a: int, b: int) -> bool:
        return _motion_free(scene, waypoints[a], waypoints[b], resolution)

    while i < last:
        before = i
        if time.perf_counter() > deadline or (stop is not None and stop()):  # keep the rest as it is
            kept += list(range(i + 1, last + 1))
            kept_labels += labels[i:]
            kept_certified += list(certified[i:])
            break
        checked = False  # whether the edge from ``before`` to the new ``i`` was checked as a whole here
        if i + 1 < last and free(i, last):
            i, checked = last, True
        elif i + 1 == last:
            i = last
        else:
            reachable, blocked = i + 1, last
            while blocked - reachable > 1:
                middle = (reachable + blocked) // 2
                if free(i, middle):
                    reachable, checked = middle, True
                else:
                    blocked = middle
            i = reachable
        kept.append(i)
        kept_labels.append(_merged(labels, before, i))
        kept_certified.append(checked if i > before + 1 else bool(certified[before]))
    return waypoints[kept], kept_labels, np.array(kept_certified, dtype=bool)


def _motion_free(scene: PlanningScene, a: np.ndarray, b: np.ndarray, resolution: MotionResolution) -> bool:
    """Whether the straight motion a -> b (both (dof,)) is free by the fast checker at ``resolution``."""
    return first_free_motion(scene.fast, a[None], b[None], resolution) is not None


def _points_at(waypoints: np.ndarray, cumulative: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge indices (n,) and configurations (n, dof) at arc lengths ``s`` (n,) along the path."""
    k = np.clip(np.searchsorted(cumulative, s, side="right") - 1, 0, len(waypoints) - 2)
    span = cumulative[k + 1] - cumulative[k]
    t = np.where(span <= 0, 0.0, (s - cumulative[k]) / np.where(span <= 0, 1.0, span))
    return k, waypoints[k] + t[:, None] * (waypoints[k + 1] - waypoints[k])


def shortcut(scene: PlanningScene, waypoints: np.ndarray, labels: list[str], options: ShortcutOptions,
             resolution: MotionResolution, deadline: float, stop: Callable[[], bool] | None = None,
             certified: np.ndarray | None = None) -> ShortcutResult:
    """A path (T', dof) from waypoints[0] to waypoints[-1], no longer than ``waypoints``, and its edge labels
    (T' - 1); ``labels`` (T - 1) names the planner of each input edge; motions checked with the fast checker at
    ``resolution``. Stops at ``deadline`` or when ``stop()`` turns true (the path so far, still no longer than the
    input). ``certified`` (T - 1,) marks input edges already checked free as whole edges at ``resolution`` (default
    none); the result's flags say which of its edges are (ShortcutResult).

    ``options.rounds`` rounds of SHORTCUTS_PER_ROUND random shortcuts; the free one saving the most length is
    applied (they are checked in order of the length they save, up to the first free one).
    """
    certified = np.zeros(len(waypoints) - 1, dtype=bool) if certified is None else np.asarray(certified, dtype=bool)
    if len(waypoints) < 3:
        return ShortcutResult(waypoints, list(labels), certified.copy())
    if resolution.adaptive and scene.fast.compiled:
        return _shortcut_compiled(scene, waypoints, list(labels), certified, options, resolution, deadline, stop)
    return shortcut_reference(scene, waypoints, labels, options, resolution, deadline, stop, certified)


def shortcut_reference(scene: PlanningScene, waypoints: np.ndarray, labels: list[str], options: ShortcutOptions,
                       resolution: MotionResolution, deadline: float, stop: Callable[[], bool] | None = None,
                       certified: np.ndarray | None = None) -> ShortcutResult:
    """``shortcut`` in numpy, one checker call per motion batch: the readable reference of the compiled stage
    (``shortcut_kernels``), and what runs where that does not apply."""
    certified = np.zeros(len(waypoints) - 1, dtype=bool) if certified is None else np.asarray(certified, dtype=bool)
    if len(waypoints) < 3:
        return ShortcutResult(waypoints, list(labels), certified.copy())
    path, labels, certified = _greedy_pass(scene, waypoints, list(labels), certified, resolution, deadline, stop)
    rng = np.random.default_rng(options.seed)
    for _ in range(options.rounds):
        if len(path) < 3 or time.perf_counter() > deadline or (stop is not None and stop()):
            break
        cumulative = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
        pairs = np.sort(rng.uniform(0.0, cumulative[-1], (SHORTCUTS_PER_ROUND, 2)), axis=1)
        k1s, starts = _points_at(path, cumulative, pairs[:, 0])
        k2s, stops = _points_at(path, cumulative, pairs[:, 1])
        within = k1s != k2s  # both ends on one edge: nothing to save
        k1s, starts, k2s, stops = k1s[within], starts[within], k2s[within], stops[within]
        if not len(k1s):
            continue
        saved = _savings(path, cumulative, k1s, starts, k2s, stops)
        order = np.argsort(-saved, kind="stable")  # most saved first: the first free one is the round's best
        order = order[saved[order] > 1e-9]
        if not len(order):
            continue
        best = next((int(c) for c in order if _motion_free(scene, starts[c], stops[c], resolution)), None)
        if best is None:
            continue
        k1, a, k2, b = int(k1s[best]), starts[best], int(k2s[best]), stops[best]
        labels = labels[:k1 + 1] + [_merged(labels, k1, k2 + 1)] + labels[k2:]
        # path[k1] -> a and b -> path[k2 + 1] are pieces of cut edges (unchecked on their own); a -> b was checked
        certified = np.concatenate([certified[:k1], [False, True, False], certified[k2 + 1:]])
        path, labels, certified = _drop_duplicates(np.concatenate([path[:k1 + 1], a[None], b[None], path[k2 + 1:]]),
                                                   labels, certified)
    return ShortcutResult(path, labels, certified)


def _shortcut_compiled(scene: PlanningScene, waypoints: np.ndarray, labels: list[str], certified: np.ndarray,
                       options: ShortcutOptions, resolution: MotionResolution, deadline: float,
                       stop: Callable[[], bool] | None) -> ShortcutResult:
    """``shortcut`` by ``shortcut_kernels``: one compiled call per greedy jump and per round, the deadline and
    ``stop`` looked at between calls, as the reference does."""
    inputs = scene.fast._kernel_inputs
    motion = (scene.robot.joint_lever_arms_m.astype(float), float(resolution.max_link_displacement_m),
              float(resolution.max_joint_step_rad or 0.0))
    rows = np.ascontiguousarray(waypoints, dtype=float)
    kept, kept_labels, kept_certified = [0], [], []
    i, last = 0, len(rows) - 1
    while i < last:
        if time.perf_counter() > deadline or (stop is not None and stop()):  # keep the rest as it is
            kept += list(range(i + 1, last + 1))
            kept_labels += labels[i:]
            kept_certified += list(certified[i:])
            break
        j, checked, evaluated = shortcut_kernels.greedy_jump(rows, i, motion, *inputs)
        scene.fast.checks += int(evaluated)
        kept.append(int(j))
        kept_labels.append(_merged(labels, i, j))
        kept_certified.append(bool(checked) if j > i + 1 else bool(certified[i]))
        i = int(j)
    names = sorted(set(kept_labels) - {MERGED_LABEL})
    ids = {name: k for k, name in enumerate(names)} | {MERGED_LABEL: shortcut_kernels.SHORTCUT_LABEL}
    n = len(kept)
    capacity = n + options.rounds + 1  # a round adds at most one row
    path = np.empty((capacity, rows.shape[1]))
    path[:n] = rows[kept]
    label_ids = np.zeros(capacity - 1, dtype=np.int64)
    label_ids[:n - 1] = [ids[name] for name in kept_labels]
    flags = np.zeros(capacity - 1, dtype=bool)
    flags[:n - 1] = kept_certified
    rng = np.random.default_rng(options.seed)
    for _ in range(options.rounds):
        if n < 3 or time.perf_counter() > deadline or (stop is not None and stop()):
            break
        n, evaluated = shortcut_kernels.shortcut_round(path, n, label_ids, flags,
                                                       rng.random((SHORTCUTS_PER_ROUND, 2)), motion, *inputs)
        scene.fast.checks += int(evaluated)
    names_by_id = {k: name for name, k in ids.items()}
    return ShortcutResult(path[:n].copy(), [names_by_id[int(k)] for k in label_ids[:n - 1]], flags[:n - 1].copy())


def _savings(path: np.ndarray, cumulative: np.ndarray, k1: np.ndarray, a: np.ndarray, k2: np.ndarray,
             b: np.ndarray) -> np.ndarray:
    """Length saved (n,) by replacing the path between points ``a`` on edges ``k1`` and ``b`` on edges ``k2``
    (n, dof) by straight motions."""
    along = (np.linalg.norm(path[k1 + 1] - a, axis=1) + cumulative[k2] - cumulative[k1 + 1]
             + np.linalg.norm(b - path[k2], axis=1))
    return along - np.linalg.norm(b - a, axis=1)


def _drop_duplicates(path: np.ndarray, labels: list[str],
                     certified: np.ndarray) -> tuple[np.ndarray, list[str], np.ndarray]:
    """path without zero-length edges (and their labels and flags); the last row stays the path's end."""
    moving = np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-12
    keep = np.concatenate([[True], moving])
    kept = path[keep]
    kept[-1] = path[-1]
    return kept, [label for label, m in zip(labels, moving, strict=True) if m], certified[moving]


def warm_up_shortcut(robot: RobotModel) -> float:
    """Call both compiled shortcut kernels once for ``robot`` in a one-point workspace out of its reach, so that numba
    compiles (or loads its cache of) them before the first plan; seconds taken."""
    began = time.perf_counter()
    far = np.full((1, robot.workspace_dim), 50.0)
    scene = PlanningScene.build(robot, Workspace.from_points(far, dim=robot.workspace_dim), None, roadmap=False)
    if not scene.fast.compiled:
        return time.perf_counter() - began
    limits = robot.joint_limits_rad
    path = limits.mean(axis=1) + np.linspace(0.0, 0.05, 3)[:, None] * (limits[:, 1] - limits[:, 0])
    resolution = MotionResolution()
    motion = (robot.joint_lever_arms_m.astype(float), float(resolution.max_link_displacement_m), 0.0)
    shortcut_kernels.greedy_jump(path, 0, motion, *scene.fast._kernel_inputs)
    rows = np.concatenate([path, np.zeros((1, robot.dof))])
    shortcut_kernels.shortcut_round(rows, 3, np.zeros(3, dtype=np.int64), np.zeros(3, dtype=bool),
                                    np.random.default_rng(0).random((SHORTCUTS_PER_ROUND, 2)), motion,
                                    *scene.fast._kernel_inputs)
    return time.perf_counter() - began
