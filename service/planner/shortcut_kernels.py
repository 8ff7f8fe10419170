"""Compiled (numba: nopython, nogil, cached) twin of the shortcut stage (``service.planner.shortcut``), decision for
decision: one greedy jump per ``greedy_jump`` call and one random round per ``shortcut_round`` call (the deadline
and the stop signal are looked at between calls), with motions marched by the compiled adaptive march of the fast
checker (``check_kernels._march``).

The readable reference is ``shortcut.shortcut_reference`` (numpy, one checker
call per motion batch); ``tests/service/planner/test_shortcut_kernels.py`` holds both equal on random paths. Edge
labels travel as small integers (``SHORTCUT_LABEL`` for an edge across several labels), certified flags as bools.

``robot``, ``world``, ``levers``: ``check_kernels.kernel_inputs``; ``motion`` = (joint lever arms (dof,) m, max link
displacement m, max joint step rad or <= 0 for none), as in ``descent_kernels``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from service.planner.descent_kernels import _collides, _motion_scratch

SHORTCUT_LABEL = -1
"""Label id of an edge that replaces edges of several labels."""
SHORTCUTS_PER_ROUND = 8


@njit(cache=True, nogil=True)
def greedy_jump(waypoints, i, motion, robot, world, levers):
    """``_greedy_pass``'s jump from kept waypoint i of waypoints (T, dof): (j, checked, evaluated), the farthest
    later waypoint j a free straight motion reaches (the end first, then a binary search between i + 1, always
    reachable, and the end), whether i -> j was checked here as a whole edge, and the configurations evaluated."""
    scratch = _motion_scratch(waypoints.shape[1], robot, levers)
    counter = np.zeros(1, dtype=np.int64)
    last = waypoints.shape[0] - 1
    if i + 1 == last:
        return last, False, 0
    if not _collides(waypoints[i], waypoints[last], motion, robot, world, levers, scratch, counter):
        return last, True, counter[0]
    reachable, blocked, checked = i + 1, last, False
    while blocked - reachable > 1:
        middle = (reachable + blocked) // 2
        if not _collides(waypoints[i], waypoints[middle], motion, robot, world, levers, scratch, counter):
            reachable, checked = middle, True
        else:
            blocked = middle
    return reachable, checked, counter[0]


@njit(cache=True, nogil=True)
def _norm(a, b):
    """‖b - a‖ for a, b (dof,), summed in index order as numpy's norm of a short row."""
    total = 0.0
    for d in range(a.shape[0]):
        total += (b[d] - a[d]) ** 2
    return math.sqrt(total)


@njit(cache=True, nogil=True)
def _point_at(path, n, cumulative, s, out):
    """Edge index of arc length s along path[:n] (``_points_at``), the configuration there written into out."""
    k = np.searchsorted(cumulative[:n], s, side="right") - 1
    k = min(max(k, 0), n - 2)
    span = cumulative[k + 1] - cumulative[k]
    t = 0.0 if span <= 0 else (s - cumulative[k]) / span
    for d in range(path.shape[1]):
        out[d] = path[k, d] + t * (path[k + 1, d] - path[k, d])
    return k


@njit(cache=True, nogil=True)
def shortcut_round(path, n, labels, certified, uniforms, motion, robot, world, levers):
    """One round of random shortcuts on path[:n] (path (capacity >= n + 2, dof), labels (capacity - 1,) int64,
    certified (capacity - 1,) bool, updated in place): SHORTCUTS_PER_ROUND pairs of arc lengths uniforms (R, 2)
    (in [0, 1), scaled by the path's length), checked in order of the length they save until the first free one,
    which is applied. (new n, evaluated configurations)."""
    dof = path.shape[1]
    cumulative = np.zeros(n)
    for k in range(n - 1):
        cumulative[k + 1] = cumulative[k] + _norm(path[k], path[k + 1])
    rounds = uniforms.shape[0]
    starts, stops = np.empty((rounds, dof)), np.empty((rounds, dof))
    k1s, k2s = np.empty(rounds, dtype=np.int64), np.empty(rounds, dtype=np.int64)
    saved = np.empty(rounds)
    kept = 0
    for r in range(rounds):
        s1, s2 = cumulative[n - 1] * uniforms[r, 0], cumulative[n - 1] * uniforms[r, 1]
        if s2 < s1:
            s1, s2 = s2, s1
        k1 = _point_at(path, n, cumulative, s1, starts[kept])
        k2 = _point_at(path, n, cumulative, s2, stops[kept])
        if k1 == k2:  # both ends on one edge: nothing to save
            continue
        along = (_norm(starts[kept], path[k1 + 1]) + cumulative[k2] - cumulative[k1 + 1]
                 + _norm(path[k2], stops[kept]))
        k1s[kept], k2s[kept], saved[kept] = k1, k2, along - _norm(starts[kept], stops[kept])
        kept += 1
    counter = np.zeros(1, dtype=np.int64)
    if kept == 0:
        return n, 0
    scratch = _motion_scratch(dof, robot, levers)
    best = -1
    for c in np.argsort(-saved[:kept], kind="mergesort"):  # most saved first: the first free one is the best
        if saved[c] <= 1e-9:
            break
        if not _collides(starts[c], stops[c], motion, robot, world, levers, scratch, counter):
            best = c
            break
    if best < 0:
        return n, counter[0]
    k1, k2 = k1s[best], k2s[best]
    merged = labels[k1]
    for e in range(k1 + 1, k2 + 1):
        if labels[e] != merged:
            merged = SHORTCUT_LABEL
            break
    # the new rows: path[:k1 + 1], a, b, path[k2 + 1:n]; edges: ..., k1: path[k1] -> a (a cut piece), a -> b
    # (checked), b -> path[k2 + 1] (a cut piece, label of edge k2), then the edges after k2
    tail = n - (k2 + 1)
    new_path = np.empty((k1 + 3 + tail, dof))
    new_labels = np.empty(k1 + 2 + tail, dtype=np.int64)
    new_certified = np.empty(k1 + 2 + tail, dtype=np.bool_)
    new_path[:k1 + 1] = path[:k1 + 1]
    new_path[k1 + 1] = starts[best]
    new_path[k1 + 2] = stops[best]
    new_path[k1 + 3:] = path[k2 + 1:n]
    new_labels[:k1 + 1] = labels[:k1 + 1]
    new_labels[k1 + 1] = merged
    new_labels[k1 + 2:] = labels[k2:n - 1]
    new_certified[:k1] = certified[:k1]
    new_certified[k1], new_certified[k1 + 1], new_certified[k1 + 2] = False, True, False
    new_certified[k1 + 3:] = certified[k2 + 1:n - 1]
    # drop zero-length edges; the last row stays the path's end
    count = 1
    path[0] = new_path[0]
    for e in range(new_path.shape[0] - 1):
        if _norm(new_path[e], new_path[e + 1]) > 1e-12:
            path[count] = new_path[e + 1]
            labels[count - 1] = new_labels[e]
            certified[count - 1] = new_certified[e]
            count += 1
    path[count - 1] = new_path[new_path.shape[0] - 1]
    return count, counter[0]
