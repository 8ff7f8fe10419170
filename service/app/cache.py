"""LRU cache of planning scenes (checkers and generated weights) keyed by a content hash of the workspace."""

from __future__ import annotations

import hashlib
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

from service.collision import FCLCollisionChecker
from service.errors import C2GError
from service.planner import PlanningScene


class UnknownWorkspaceError(C2GError, KeyError):
    """A workspace id that is not (or no longer) cached."""

    def __init__(self, workspace_id: str, cached: int, where: str | None = None) -> None:
        # the other ids are not listed: they are other clients' workspaces
        where = where or (f"{cached} cached now, at most C2G_CACHE_SIZE, least recently used evicted first; ids are "
                          f"per worker unless C2G_REDIS_URL shares them")
        super().__init__(f"unknown workspace {workspace_id!r}; expected an id returned by POST /workspaces that "
                         f"is still cached ({where}): create it again or send the obstacles inline")

    def __str__(self) -> str:
        return self.args[0]


def workspace_id(robot: str, fingerprint: str) -> str:
    """The id of a workspace for a robot: 24 hex of sha256(robot, Workspace.fingerprint)."""
    return hashlib.sha256(f"{robot};{fingerprint}".encode()).hexdigest()[:24]


COPY_WAIT_POLL_S = 0.05


class CopyWaitTimeout(Exception):
    """Every copy of a workspace stayed busy until the plan's deadline."""

    def __init__(self, workspace_id: str, copies: int) -> None:
        super().__init__(f"every one of the {copies} collision-checker copies of workspace {workspace_id!r} was "
                         f"busy until the deadline (C2G_SCENE_COPIES; clouds over {REPLICA_MAX_POINTS} points "
                         f"plan one at a time)")


class CopyWaitCancelled(Exception):
    """The plan was cancelled while it waited for a copy of its workspace."""


REPLICA_MAX_POINTS = 20_000
"""Clouds up to this size get extra FCL checkers for concurrent plans; larger ones plan one at a time."""


@dataclass
class CachedWorkspace:
    """One cached scene, planned in by one thread at a time per copy: its FCL objects hold per-query state, so
    concurrent plans ``borrow`` copies that share everything else (fast checker, generated weights)."""

    id: str
    robot: str
    scene: PlanningScene
    max_copies: int = 1
    created_unix_s: float = field(default_factory=time.time)
    shared_s: float = float("-inf")
    """When (time.monotonic) the shared store last confirmed it holds this workspace; +inf: never to be stored."""
    _free: list[PlanningScene] = field(default_factory=list)
    _copies: int = 0
    _condition: threading.Condition = field(default_factory=threading.Condition)

    @property
    def n_points(self) -> int:
        return self.scene.workspace.n_points

    @contextmanager
    def borrow(self, deadline_s: float | None = None,
               stop: Callable[[], bool] | None = None) -> Iterator[PlanningScene]:
        """A scene for one plan: a free copy, else a new one (up to ``max_copies``, clouds of at most
        REPLICA_MAX_POINTS), else wait for one to come back: until ``deadline_s`` (time.perf_counter; then
        CopyWaitTimeout) and while ``stop()`` is false (checked every 50 ms; then CopyWaitCancelled)."""
        limit = self.max_copies if self.n_points <= REPLICA_MAX_POINTS else 1
        with self._condition:
            while not self._free and self._copies >= limit:
                if stop is not None and stop():
                    raise CopyWaitCancelled(self.id)
                left = None if deadline_s is None else deadline_s - time.perf_counter()
                if left is not None and left <= 0:
                    raise CopyWaitTimeout(self.id, limit)
                self._condition.wait(COPY_WAIT_POLL_S if left is None else min(COPY_WAIT_POLL_S, left))
            scene = self._free.pop() if self._free else None
            if scene is None:
                self._copies += 1
                first = self._copies == 1
        if scene is None:
            try:
                scene = self.scene if first else self._copy()
            except BaseException:
                with self._condition:
                    self._copies -= 1
                    self._condition.notify()
                raise
        try:
            yield scene
        finally:
            with self._condition:
                self._free.append(scene)
                self._condition.notify()

    def _copy(self) -> PlanningScene:
        scene = self.scene
        return replace(scene, exact=FCLCollisionChecker(scene.robot, scene.workspace, scene.exact.options))


class WorkspaceCache:
    """Thread-safe LRU of at most ``capacity`` workspaces holding at most ``max_points`` points together (the
    newest entry always stays). ``on_hit``/``on_miss`` count lookups (metrics)."""

    def __init__(self, capacity: int, on_hit: Callable[[], None] | None = None,
                 on_miss: Callable[[], None] | None = None, max_points: int | None = None,
                 copies_per_workspace: int = 1) -> None:
        self.capacity = capacity
        self.max_points = max_points
        self.copies_per_workspace = copies_per_workspace
        self._entries: OrderedDict[str, CachedWorkspace] = OrderedDict()
        self._lock = threading.Lock()
        self._building: dict[str, threading.Lock] = {}
        self._on_hit, self._on_miss = on_hit or (lambda: None), on_miss or (lambda: None)

    def __len__(self) -> int:
        return len(self._entries)

    @property
    def total_points(self) -> int:
        with self._lock:
            return sum(entry.n_points for entry in self._entries.values())

    def ids(self) -> tuple[str, ...]:
        with self._lock:
            return tuple(self._entries)

    def get(self, key: str) -> CachedWorkspace:
        """The entry for ``key`` (now most recently used); UnknownWorkspaceError says how to get one."""
        with self._lock:
            entry = self._entries.get(key)
            if entry is None:
                self._on_miss()
                raise UnknownWorkspaceError(key, len(self._entries))
            self._entries.move_to_end(key)
            self._on_hit()
            return entry

    def get_or_build(self, key: str, robot: str | None,
                     build: Callable[[], PlanningScene]) -> tuple[CachedWorkspace, bool]:
        """The cached entry for ``key``, else ``build()`` it (once, even when asked concurrently) and insert it,
        evicting the least recently used; returns (entry, was_cached). ``robot`` None: the built scene's robot."""
        with self._lock:
            entry = self._entries.get(key)
            if entry is not None:
                self._entries.move_to_end(key)
                self._on_hit()
                return entry, True
            building = self._building.setdefault(key, threading.Lock())
        with building:
            with self._lock:
                entry = self._entries.get(key)
                if entry is not None:  # built by a concurrent request while this one waited
                    self._entries.move_to_end(key)
                    self._on_hit()
                    return entry, True
            self._on_miss()
            try:
                scene = build()
                entry = CachedWorkspace(key, robot or scene.robot.name, scene, self.copies_per_workspace)
            finally:
                with self._lock:
                    self._building.pop(key, None)
            with self._lock:
                self._entries[key] = entry
                self._entries.move_to_end(key)
                self._evict()
            return entry, False

    def _evict(self) -> None:
        """Drop least recently used entries beyond the capacity or the point budget (lock held)."""
        total = sum(entry.n_points for entry in self._entries.values())
        while len(self._entries) > 1 and (len(self._entries) > self.capacity or (
                self.max_points is not None and total > self.max_points)):
            _, dropped = self._entries.popitem(last=False)
            total -= dropped.n_points

    def delete(self, key: str) -> None:
        """Drop ``key``; UnknownWorkspaceError when it is not cached."""
        with self._lock:
            if self._entries.pop(key, None) is None:
                raise UnknownWorkspaceError(key, len(self._entries))
