"""The roadmap repair: the robot's roadmap invalidated for the scene, queried from the descent's waypoints.

A robot folder may ship ``roadmap.npz`` (``c2g-train roadmap``: free of self-collision and the table, its edges
checked once). ``SceneRoadmap`` invalidates it for one workspace on a background thread as the scene is built
(compiled kernels that release the GIL, ``service.roadmap.validity``), so a plan that needs it rarely waits; a
query appends its roots (waypoints of the validated descent prefix, the start among them) and the goal, joins
each to its nearest free roadmap vertices and every root to the goal by edges checked the same way, and runs
Dijkstra from all roots at once. Every edge it returns is free for the fast motion check; the planner still
validates the path with FCL before it keeps it.
"""

from __future__ import annotations

import concurrent.futures
import functools
import hashlib
import itertools
import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from service.planner.cost_functions import wrapped_difference
from service.roadmap.cache import load_roadmap_file
from service.roadmap.neighbours import wrapped_differences
from service.roadmap.roadmap import Roadmap
from service.roadmap.validity import (
    DRMOptions,
    InconsistentEdgeStatusError,
    RoadmapValidity,
    extend_validity,
    invalidate_roadmap,
    self_table_edges_free,
)
from service.robots import RobotModel
from service.workspace import Box, Workspace

logger = logging.getLogger(__name__)

ROADMAP_FILE = "roadmap.npz"
REPAIR_ENV = "C2G_ROADMAP_REPAIR"
"""Set to 0 to turn the roadmap repair off (no background invalidation, no start-up compilation): RRT-Connect
alone repairs, as for robots without a roadmap. The test suite sets it for all but the roadmap's own tests."""


def repair_enabled() -> bool:
    """Whether ``$C2G_ROADMAP_REPAIR`` allows the roadmap repair (default on)."""
    return os.environ.get(REPAIR_ENV, "1").strip() not in ("0", "false", "off", "no")
_INVALIDATIONS = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="c2g-roadmap")


def roadmap_path(robot: RobotModel) -> Path:
    """Where ``robot``'s roadmap lives: ``roadmap.npz`` beside its URDF."""
    return Path(robot.urdf_path).parent / ROADMAP_FILE


@functools.lru_cache(maxsize=8)
def robot_roadmap(robot: RobotModel) -> Roadmap | None:
    """The roadmap shipped in ``robot``'s folder (loaded once per process), None when there is none; a file built
    for another URDF is refused with a warning (the planner then repairs with RRT-Connect alone)."""
    path = roadmap_path(robot)
    if not path.is_file():
        return None
    try:
        return load_roadmap_file(robot, path)
    except (ValueError, KeyError, OSError) as error:
        logger.warning("roadmap repair off for %s: %s", robot.name, error)
        return None


EDGE_PASS_VERSION = 1
"""Part of ``roadmap_fingerprint``: raise it when the edge pass's statuses change meaning."""


@functools.lru_cache(maxsize=8)
def roadmap_fingerprint(robot: RobotModel) -> str | None:
    """What an edge pass of ``robot``'s roadmap depends on besides the workspace (the roadmap's vertices and edges,
    the URDF, the invalidation's options, EDGE_PASS_VERSION), hashed: edge statuses computed under another
    fingerprint are not reused. None when the robot ships no roadmap."""
    roadmap = robot_roadmap(robot)
    if roadmap is None:
        return None
    digest = hashlib.sha256(repr((EDGE_PASS_VERSION, roadmap.robot_name, roadmap.urdf_sha256, roadmap.spec,
                                  DRMOptions())).encode())
    for array in (roadmap.vertices, roadmap.edges):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()[:24]


@dataclass(frozen=True)
class LaterEdgePass:
    """An edge pass being computed elsewhere (another replica's, for a workspace it has just created): ``fetch()``
    gives it (statuses, counts) or None, asked once after ``wait_s``; only then, if it is not there, is it computed
    here."""

    wait_s: float
    fetch: Callable[[], tuple[np.ndarray, np.ndarray] | None]


class SceneRoadmap:
    """``roadmap`` invalidated for ``workspace`` (started on a background thread at construction); with
    ``known_edges`` (statuses, counts of an earlier edge pass for this workspace, e.g. another replica's) the edge
    pass is taken from them (checked against this vertex pass; computed after all when they do not fit); with a
    ``LaterEdgePass`` the invalidation starts after its wait, with what its fetch gives."""

    def __init__(self, robot: RobotModel, roadmap: Roadmap, workspace: Workspace,
                 known_edges: tuple[np.ndarray, np.ndarray] | LaterEdgePass | None = None) -> None:
        self.robot, self.roadmap = robot, roadmap
        self.edges_reused = False
        """Whether the edge pass came from elsewhere (set once the invalidation is done)."""
        if isinstance(known_edges, LaterEdgePass):
            self._future: concurrent.futures.Future = concurrent.futures.Future()
            timer = threading.Timer(max(known_edges.wait_s, 0.0), self._start_later, (workspace, known_edges.fetch))
            timer.daemon = True
            timer.start()
        else:
            self._future = _INVALIDATIONS.submit(self._invalidate, workspace, known_edges)

    def _start_later(self, workspace: Workspace, fetch) -> None:
        def fetched_then_invalidated() -> RoadmapValidity:
            try:
                known = fetch()
            except Exception:  # the store's own failures come back as None; anything else: compute here
                logger.exception("fetching the roadmap edge pass failed for %s", self.robot.name)
                known = None
            return self._invalidate(workspace, known)

        def settle(inner: concurrent.futures.Future) -> None:
            if inner.exception() is not None:
                self._future.set_exception(inner.exception())
            else:
                self._future.set_result(inner.result())

        try:
            _INVALIDATIONS.submit(fetched_then_invalidated).add_done_callback(settle)
        except RuntimeError as error:  # the interpreter is shutting down
            self._future.set_exception(error)

    def _invalidate(self, workspace: Workspace, known_edges) -> RoadmapValidity:
        if known_edges is not None:
            try:
                validity = invalidate_roadmap(self.robot, self.roadmap, workspace, known_edges=known_edges)
                self.edges_reused = True
                return validity
            except InconsistentEdgeStatusError as error:
                logger.warning("stored roadmap edge statuses refused for %s (computed again): %s", self.robot.name,
                               error)
        return invalidate_roadmap(self.robot, self.roadmap, workspace)

    def when_ready(self, callback: Callable[[RoadmapValidity], None]) -> None:
        """Call ``callback(validity)`` (on the invalidation thread, or now when done) once the invalidation is done,
        unless it failed; exceptions it raises are logged."""
        def done(future: concurrent.futures.Future) -> None:
            if future.cancelled() or future.exception() is not None:
                return
            try:
                callback(future.result())
            except Exception:
                logger.exception("roadmap invalidation callback failed for %s", self.robot.name)
        self._future.add_done_callback(done)

    def validity(self, wait_s: float) -> RoadmapValidity | None:
        """The invalidated roadmap, waiting at most ``wait_s`` for it; None when it is not ready or failed."""
        try:
            return self._future.result(timeout=max(wait_s, 0.0))
        except concurrent.futures.TimeoutError:
            return None
        except Exception:  # a failed invalidation turns the repair off for this scene, never a plan's error
            logger.exception("roadmap invalidation failed for %s", self.robot.name)
            return None

    def solve(self, roots: np.ndarray, goal: np.ndarray, wait_s: float) -> tuple[int, np.ndarray] | None:
        """A path (T, dof) rad from one of ``roots`` (k, dof; within the joint limits, free) to a lift of ``goal``
        over free roadmap edges, continuous with its root on continuous joints, and that root's index; None when
        the roadmap is not ready within ``wait_s`` or joins no root to the goal."""
        validity = self.validity(wait_s)
        if validity is None:
            return None
        return query_roadmap(self.robot, self.roadmap, validity, roots, goal)


LAZY_ROUNDS = 2
"""Searches a query may run before it checks every new edge at once (``query_roadmap``). A search costs about 1 ms on
gen3's 5,000-vertex roadmap, checking all of a query's 200-odd new edges about 15 ms; on 93 repairs captured from
random and hard-family gen3 scenes (a one-off measurement, docs/planner.md), 2 searches gave the lowest mean (5.6 ms
against 5.8 with 4, 6.3 with 8 and 7.1 uncapped; the queries that fail end in the full check whatever the cap)."""


def query_roadmap(robot: RobotModel, roadmap: Roadmap, validity: RoadmapValidity, roots: np.ndarray,
                  goal: np.ndarray, lazy_rounds: int = LAZY_ROUNDS) -> tuple[int, np.ndarray] | None:
    """``roots`` (k, dof) and ``goal`` appended to ``validity`` (each joined to its nearest free roadmap vertices,
    every root to the goal), Dijkstra from every root at once: (root index, path (T, dof) rad continuous with that
    root, ending at a lift of the goal), or None when no root reaches the goal.

    Before any search, the goal must keep a join that passes both checks (``_goal_joined``: its shortest join
    first, the others only if that one fails); else no root reaches it.

    Lazy in the new edges' self/table check (the dearer of their two): each search counts every new edge the
    obstacles leave free; only the new edges its path takes are then checked, and one that fails is dropped before
    the next search. A path whose edges all pass is a shortest one over the edges that pass both checks (every
    search runs on a graph that holds them all), as the search with every edge checked first would give; after
    ``lazy_rounds`` searches the new edges not yet checked are checked at once (so a query never costs much more
    than that), the goal's or the roots', whichever has fewer left, first: when no edge of that side passes, the
    query ends there (every path takes one), the other side unchecked."""
    base = len(validity.vertices)
    extended = extend_validity(robot, roadmap, validity, np.concatenate([roots, goal[None]]), query=True,
                               self_table=False)
    first_new = len(validity.edges)
    new_edges = extended.edges[first_new:]
    usable = extended.edge_free.copy()
    unchecked = np.zeros(len(usable), dtype=bool)
    unchecked[first_new:] = usable[first_new:]
    index_of = {(int(a), int(b)): first_new + i for i, (a, b) in enumerate(new_edges)}
    target, sources = base + len(roots), base + np.arange(len(roots))
    goal_side, root_side = np.zeros(len(usable), dtype=bool), np.zeros(len(usable), dtype=bool)
    goal_side[first_new:] = new_edges[:, 1] == target  # pairs are (low, high): the goal is the highest vertex
    root_side[first_new:] = (new_edges[:, 1] < target) | (new_edges[:, 0] >= base)
    if not _goal_joined(robot, roadmap, extended, goal_side, usable, unchecked):
        return None
    base_graph = validity.graph()  # the workspace's free roadmap: only the new edges change from search to search
    for round_ in range(lazy_rounds + 1):
        if round_ == lazy_rounds and not _check_sides(robot, roadmap, extended, (goal_side, root_side), usable,
                                                      unchecked):
            return None
        graph = _with_edges(base_graph, extended, first_new + np.flatnonzero(usable[first_new:]), target + 1)
        distances, predecessors, nearest = dijkstra(graph, directed=False, indices=sources, min_only=True,
                                                    return_predecessors=True)
        if not np.isfinite(distances[target]):
            return None
        chain = [target]
        while predecessors[chain[-1]] >= 0:
            chain.append(int(predecessors[chain[-1]]))
        chain.reverse()
        taken = [index_of[min(a, b), max(a, b)] for a, b in itertools.pairwise(chain)
                 if max(a, b) >= base]
        to_check = np.array([edge for edge in taken if unchecked[edge]], dtype=np.int64)
        if not _check_self_table(robot, roadmap, extended, to_check, usable, unchecked):
            continue
        root = int(nearest[target]) - base
        vertices = extended.vertices[chain]
        steps = wrapped_difference(vertices[:-1], vertices[1:], np.asarray(robot.continuous_joints, dtype=bool))
        return root, np.concatenate([roots[root][None], roots[root] + np.cumsum(steps, axis=0)])
    raise AssertionError("the last search runs on checked edges only")  # unreachable


def _with_edges(graph: csr_matrix, extended: RoadmapValidity, edges: np.ndarray, size: int) -> csr_matrix:
    """``graph`` (N, N) padded to (size, size) with ``edges`` (indices into ``extended.edges``, each joining a vertex
    from N on) added: the same matrix as building it from all those edges at once."""
    padded = csr_matrix((graph.data, graph.indices, np.concatenate([graph.indptr, np.full(size - graph.shape[0],
                                                                                          graph.indptr[-1])])),
                        shape=(size, size))
    pairs = extended.edges[edges]
    return padded + csr_matrix((extended.costs[edges], (pairs[:, 0], pairs[:, 1])), shape=(size, size))


def _goal_joined(robot: RobotModel, roadmap: Roadmap, extended: RoadmapValidity, goal_side: np.ndarray,
                 usable: np.ndarray, unchecked: np.ndarray) -> bool:
    """Whether one of the goal's new edges (``goal_side``, flags over ``extended.edges``) free of the obstacles also
    passes the self/table check: the shortest is checked first and, only when it fails, the others at once. A goal
    none of whose joins pass ends the query before any search (on random gen3 scenes most failed queries end so:
    the goal's joins hit the table); where the first passes, the query has checked at most one edge more than it would
    have."""
    waiting = np.flatnonzero(goal_side & unchecked)
    if not len(waiting):
        return bool(usable[goal_side].any())
    shortest = waiting[np.argmin(extended.costs[waiting])]
    if _check_self_table(robot, roadmap, extended, shortest[None], usable, unchecked):
        return True
    _check_self_table(robot, roadmap, extended, waiting[waiting != shortest], usable, unchecked)
    return bool(usable[goal_side].any())


def _check_sides(robot: RobotModel, roadmap: Roadmap, extended: RoadmapValidity, sides: tuple[np.ndarray, np.ndarray],
                 usable: np.ndarray, unchecked: np.ndarray) -> bool:
    """Check the ``unchecked`` edges of both ``sides`` (flags over ``extended.edges``: the new edges joining the
    goal, those joining a root; every new edge is in one or both), the side with fewer unchecked first
    (``_check_self_table``). False, the other side left unchecked, when no edge of a side stays ``usable``: then no
    path joins a root to the goal."""
    for side in sorted(sides, key=lambda flags: np.count_nonzero(flags & unchecked)):
        _check_self_table(robot, roadmap, extended, np.flatnonzero(side & unchecked), usable, unchecked)
        if not usable[side].any():
            return False
    return True


def _check_self_table(robot: RobotModel, roadmap: Roadmap, extended: RoadmapValidity, edges: np.ndarray,
                      usable: np.ndarray, unchecked: np.ndarray) -> bool:
    """Check ``edges`` (indices into ``extended.edges``) against self-collision and the table; those that fail are
    no longer ``usable``; all are no longer ``unchecked``. Whether every one passed."""
    if not len(edges):
        return True
    pairs = extended.edges[edges]
    q_from = extended.vertices[pairs[:, 0]]
    q_to = q_from + wrapped_differences(robot, q_from, extended.vertices[pairs[:, 1]])
    passed = self_table_edges_free(robot, roadmap, q_from, q_to)
    usable[edges[~passed]] = False
    unchecked[edges] = False
    return bool(passed.all())


def scene_roadmap(robot: RobotModel, workspace: Workspace,
                  known_edges: tuple[np.ndarray, np.ndarray] | LaterEdgePass | None = None) -> SceneRoadmap | None:
    """A ``SceneRoadmap`` (see there for ``known_edges``) when ``robot`` ships a roadmap (and the repair is
    enabled), else None."""
    roadmap = robot_roadmap(robot) if repair_enabled() else None
    return None if roadmap is None else SceneRoadmap(robot, roadmap, workspace, known_edges)


def wait_budget_s(deadline: float, share: float = 0.3) -> float:
    """How long a plan may wait for its scene's roadmap: ``share`` of the time left before ``deadline``."""
    return share * max(deadline - time.perf_counter(), 0.0)


def warm_up(robot: RobotModel) -> float | None:
    """Load ``robot``'s roadmap and run its invalidation and a query's extension once on an obstacle far away, so
    that numba compiles (or loads its cache of) every kernel before the first request; seconds taken, or None when
    the robot ships no roadmap or the repair is off."""
    roadmap = robot_roadmap(robot) if repair_enabled() else None
    if roadmap is None:
        return None
    began = time.perf_counter()
    far = Workspace.from_primitives([Box((100.0, 100.0, 100.0), (0.1, 0.1, 0.1))])
    validity = invalidate_roadmap(robot, roadmap, far)
    extend_validity(robot, roadmap, validity, roadmap.vertices[:2], query=True)
    return time.perf_counter() - began
