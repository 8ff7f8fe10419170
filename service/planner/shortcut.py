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

from service.collision.motion import MotionResolution, check_motions_validated, first_free_motion
from service.planner.scene import PlanningScene
from service.planner.stages import InvalidPlanOptionsError

SHORTCUTS_PER_ROUND = 8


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
    """waypoints (T', dof) rad, no longer than the input path, same ends; labels (T' - 1,): each edge's planner."""

    waypoints: np.ndarray
    labels: list[str]


def _merged(labels: list[str], first: int, stop: int) -> str:
    """Label of a straight edge replacing edges first .. stop - 1."""
    span = set(labels[first:stop])
    return span.pop() if len(span) == 1 else "shortcut"


def _greedy_pass(scene: PlanningScene, waypoints: np.ndarray, labels: list[str], resolution: MotionResolution,
                 deadline: float, stop: Callable[[], bool] | None = None) -> tuple[np.ndarray, list[str]]:
    """From each kept waypoint, jump as far along the path as a free straight motion reaches: the end is tried
    first, then a binary search between the next waypoint (always reachable: an existing edge) and the end."""
    kept, kept_labels = [0], []
    i, last = 0, len(waypoints) - 1

    def free(a: int, b: int) -> bool:
        return not check_motions_validated(scene.fast, waypoints[a:a + 1], waypoints[b:b + 1], resolution)[0]

    while i < last:
        before = i
        if time.perf_counter() > deadline or (stop is not None and stop()):  # keep the rest as it is
            kept += list(range(i + 1, last + 1))
            kept_labels += labels[i:]
            break
        if i + 1 == last or free(i, last):
            i = last
        else:
            reachable, blocked = i + 1, last
            while blocked - reachable > 1:
                middle = (reachable + blocked) // 2
                if free(i, middle):
                    reachable = middle
                else:
                    blocked = middle
            i = reachable
        kept.append(i)
        kept_labels.append(_merged(labels, before, i))
    return waypoints[kept], kept_labels


def _points_at(waypoints: np.ndarray, cumulative: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge indices (n,) and configurations (n, dof) at arc lengths ``s`` (n,) along the path."""
    k = np.clip(np.searchsorted(cumulative, s, side="right") - 1, 0, len(waypoints) - 2)
    span = cumulative[k + 1] - cumulative[k]
    t = np.where(span <= 0, 0.0, (s - cumulative[k]) / np.where(span <= 0, 1.0, span))
    return k, waypoints[k] + t[:, None] * (waypoints[k + 1] - waypoints[k])


def shortcut(scene: PlanningScene, waypoints: np.ndarray, labels: list[str], options: ShortcutOptions,
             resolution: MotionResolution, deadline: float, stop: Callable[[], bool] | None = None) -> ShortcutResult:
    """A path (T', dof) from waypoints[0] to waypoints[-1], no longer than ``waypoints``, and its edge labels
    (T' - 1); ``labels`` (T - 1) names the planner of each input edge; motions checked with the fast checker at
    ``resolution``. Stops at ``deadline`` or when ``stop()`` turns true (the path so far, still no longer than the
    input).

    ``options.rounds`` rounds of SHORTCUTS_PER_ROUND random shortcuts; the free one saving the most length is
    applied (they are checked in order of the length they save, up to the first free one).
    """
    if len(waypoints) < 3:
        return ShortcutResult(waypoints, list(labels))
    path, labels = _greedy_pass(scene, waypoints, list(labels), resolution, deadline, stop)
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
        first = first_free_motion(scene.fast, starts[order], stops[order], resolution)
        if first is None:
            continue
        best = int(order[first])
        k1, a, k2, b = int(k1s[best]), starts[best], int(k2s[best]), stops[best]
        labels = labels[:k1 + 1] + [_merged(labels, k1, k2 + 1)] + labels[k2:]
        path, labels = _drop_duplicates(np.concatenate([path[:k1 + 1], a[None], b[None], path[k2 + 1:]]), labels)
    return ShortcutResult(path, labels)


def _savings(path: np.ndarray, cumulative: np.ndarray, k1: np.ndarray, a: np.ndarray, k2: np.ndarray,
             b: np.ndarray) -> np.ndarray:
    """Length saved (n,) by replacing the path between points ``a`` on edges ``k1`` and ``b`` on edges ``k2``
    (n, dof) by straight motions."""
    along = (np.linalg.norm(path[k1 + 1] - a, axis=1) + cumulative[k2] - cumulative[k1 + 1]
             + np.linalg.norm(b - path[k2], axis=1))
    return along - np.linalg.norm(b - a, axis=1)


def _drop_duplicates(path: np.ndarray, labels: list[str]) -> tuple[np.ndarray, list[str]]:
    """path without zero-length edges (and their labels); the last row stays the path's end."""
    moving = np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-12
    keep = np.concatenate([[True], moving])
    kept = path[keep]
    kept[-1] = path[-1]
    return kept, [label for label, m in zip(labels, moving, strict=True) if m]
