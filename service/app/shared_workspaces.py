"""Workspaces by id across workers and replicas: this worker's LRU first, then the shared store (C2G_REDIS_URL).

A workspace built here is published to the store. One missing here is fetched from it, its checkers rebuilt (the
fast checker's clearance grid taken from the record rather than sampled again), its weights reused when the model
that generated them is the one served here (otherwise it is encoded again and published again: stale weights are
never served), and kept in the local LRU. Local hits renew the record's TTL
now and then (TOUCH_INTERVAL_S, a quarter TTL if shorter, and at once after an outage), storing it again when
Redis lost it (a restart without persistence). Without a store this is the local cache alone.

Roadmaps: once a workspace's roadmap invalidation is done on the replica that created it (or on one that fetched it
and found no edge pass stored), its edge pass is stored beside the record (``roadmap_record``); a replica that
fetches the workspace later takes it from there and runs only the grid and the vertex pass (which check it). One
that fetches a record stored less than EDGE_PASS_WAIT_S ago, before its edge pass is there, asks again when the
record is that old (the creating replica is most likely still computing it) and computes it only if it is still
missing then.
"""

from __future__ import annotations

import logging
import time

from service.app.cache import CachedWorkspace, UnknownWorkspaceError
from service.app.roadmap_record import RoadmapRecord, decode_roadmap_record, encode_roadmap_record
from service.app.state import ServiceState
from service.app.workspace_record import CorruptRecordError, WorkspaceRecord
from service.app.workspace_store import StoreUnavailableError, WriteResult
from service.planner import PlanningScene
from service.planner.roadmap_repair import LaterEdgePass, repair_enabled, roadmap_fingerprint
from service.roadmap.validity import RoadmapValidity
from service.robots import RobotModel

logger = logging.getLogger(__name__)

TOUCH_INTERVAL_S = 30.0
EDGE_PASS_WAIT_S = 0.75  # see the module docstring: about two gen3 edge passes here
TOUCH_TTL_FRACTION = 0.25


def find_workspace(state: ServiceState, workspace_id: str) -> CachedWorkspace:
    """The workspace ``workspace_id``: UnknownWorkspaceError (→ 404) when no cache holds it, StoreUnavailableError
    (→ 503, Retry-After) when only the unreachable store could say."""
    if state.store is None:
        return state.cache.get(workspace_id)
    entry, cached = state.cache.get_or_build(workspace_id, None, lambda: _fetch(state, workspace_id))
    if cached:
        keep_shared(state, entry)
    else:
        entry.shared_s = time.monotonic()
        state.metrics.cache_size.set(len(state.cache))
    return entry


def _fetch(state: ServiceState, workspace_id: str) -> PlanningScene:
    store, fetches = state.store, state.metrics.store_fetches
    try:
        record, roadmap_data = store.get_with_roadmap(workspace_id)
    except StoreUnavailableError as error:
        fetches.labels("unavailable").inc()
        raise StoreUnavailableError(f"workspace {workspace_id!r} is not cached on this worker and {error}; retry "
                                    f"after {error.retry_after_s} s or send the obstacles inline",
                                    error.retry_after_s) from None
    except CorruptRecordError as error:
        fetches.labels("corrupt").inc()
        logger.warning("refused the record of workspace %s in %s: %s", workspace_id, store.name, error)
        raise UnknownWorkspaceError(workspace_id, len(state.cache), f"not cached on this worker, and {store.name} "
                                    f"holds no valid record for it: {error}") from None
    if record is None:
        fetches.labels("missing").inc()
        raise UnknownWorkspaceError(workspace_id, len(state.cache), f"neither on this worker nor in {store.name}, "
                                    f"whose records expire C2G_WORKSPACE_TTL_S = {store.ttl_s} s after last use")
    robot = state.robot(record.robot)
    runtime, version = state.models.runtime(robot.name), state.models.version(robot.name)
    weights = record.weights if runtime is not None and record.model_version == version else None
    if weights is not None and weights.centres.shape != (runtime.config.kernels, runtime.config.input_dim):
        weights = None
    known_edges = _roadmap_edges(state, workspace_id, robot, roadmap_data, record.stored_unix_s)
    scene = PlanningScene.build(robot, record.workspace, runtime, weights=weights,
                                encode_ms=record.encode_ms if weights is not None else 0.0, grid_samples=record.grid,
                                roadmap_edges=known_edges)
    share_roadmap(state, workspace_id, scene)  # stored once done where computed here: none stored, or one refused
    if runtime is not None and weights is None:  # another model's weights (or none): encoded again, stored again
        fetches.labels("stale").inc()
        logger.info("workspace %s: stored weights are from model %s, served %s: encoded again", workspace_id,
                    record.model_version, version)
        _put(state, record_of(state, workspace_id, scene))
    else:
        fetches.labels("hit").inc()
    return scene


def _roadmap_edges(state: ServiceState, workspace_id: str, robot: RobotModel, data: bytes | None,
                   stored_unix_s: float | None) -> tuple | LaterEdgePass | None:
    """The roadmap edge pass for a fetched workspace: (statuses, counts) from ``data`` (the bytes stored beside its
    record), a ``LaterEdgePass`` when none is stored yet but the record is younger than EDGE_PASS_WAIT_S
    (``stored_unix_s``), or None (compute it here): the robot has no roadmap or the repair is off, none is stored,
    or the stored one is not valid for this workspace and roadmap."""
    fingerprint = roadmap_fingerprint(robot) if repair_enabled() else None
    if fingerprint is None:
        return None
    age_s = None if stored_unix_s is None else max(time.time() - stored_unix_s, 0.0)
    if data is None and age_s is not None and age_s < EDGE_PASS_WAIT_S:
        def fetch() -> tuple | None:
            try:
                later = state.store.get_roadmap(workspace_id)
            except StoreUnavailableError:
                later = None
            return _decoded_edges(state, workspace_id, fingerprint, later)
        return LaterEdgePass(EDGE_PASS_WAIT_S - age_s, fetch)
    return _decoded_edges(state, workspace_id, fingerprint, data)


def _decoded_edges(state: ServiceState, workspace_id: str, fingerprint: str, data: bytes | None) -> tuple | None:
    """(statuses, counts) of the roadmap record ``data`` for ``workspace_id`` (counted by result), or None."""
    if data is None:
        state.metrics.store_roadmap_fetches.labels("missing").inc()
        return None
    try:
        record = decode_roadmap_record(data, workspace_id, fingerprint)
    except CorruptRecordError as error:
        state.metrics.store_roadmap_fetches.labels("corrupt").inc()
        logger.warning("refused the roadmap record of workspace %s: %s", workspace_id, error)
        return None
    state.metrics.store_roadmap_fetches.labels("hit").inc()
    return record.edge_status, record.edge_evaluated


def share_roadmap(state: ServiceState, workspace_id: str, scene: PlanningScene) -> None:
    """Once ``scene``'s roadmap invalidation is done, store its edge pass beside the workspace (best effort)."""
    if state.store is None or scene.roadmap is None:
        return
    fingerprint = roadmap_fingerprint(scene.robot)

    def store(validity: RoadmapValidity) -> None:
        if scene.roadmap.edges_reused:  # the stored edge pass fitted (fetched at once or after a wait)
            return
        edges = len(scene.roadmap.roadmap.edges)
        data = encode_roadmap_record(RoadmapRecord(workspace_id, fingerprint, validity.edge_status[:edges],
                                                   validity.edge_evaluated[:edges]))
        state.metrics.store_roadmap_writes.labels(str(state.store.put_roadmap(workspace_id, data))).inc()

    if fingerprint is not None:
        scene.roadmap.when_ready(store)


def record_of(state: ServiceState, workspace_id: str, scene: PlanningScene) -> WorkspaceRecord:
    """What the store keeps of ``scene``."""
    version = state.models.version(scene.robot.name) if scene.weights is not None else None
    return WorkspaceRecord(workspace_id, scene.robot.name, scene.workspace, version, scene.weights, scene.encode_ms,
                           scene.fast.grid.samples())


def _put(state: ServiceState, record: WorkspaceRecord) -> WriteResult:
    result = state.store.put(record)
    state.metrics.store_writes.labels(str(result)).inc()
    return result


def publish(state: ServiceState, entry: CachedWorkspace) -> None:
    """Store a workspace built here (best effort: one that cannot be stored now is tried again on a later hit)."""
    if state.store is None:
        return
    result = _put(state, record_of(state, entry.id, entry.scene))
    if result == WriteResult.STORED:
        share_roadmap(state, entry.id, entry.scene)
    entry.shared_s = {WriteResult.STORED: time.monotonic(), WriteResult.TOO_LARGE: float("inf")}.get(
        result, float("-inf"))


def keep_shared(state: ServiceState, entry: CachedWorkspace) -> None:
    """On a local hit: renew the record's TTL now and then; store it again when the store lost it."""
    store = state.store
    now = time.monotonic()
    interval = min(TOUCH_INTERVAL_S, store.ttl_s * TOUCH_TTL_FRACTION) if store is not None else 0.0
    if store is None or (now - entry.shared_s < interval and entry.shared_s > store.recovered_s):
        return
    entry.shared_s = now  # concurrent hits do not touch too
    touched = store.touch(entry.id)
    if touched is False:
        publish(state, entry)
    elif touched is None:
        entry.shared_s = float("-inf")


def forget_workspace(state: ServiceState, workspace_id: str) -> None:
    """Drop the workspace here and from the store (other workers' local copies age out of their LRU)."""
    try:
        state.cache.delete(workspace_id)
        local = True
    except UnknownWorkspaceError:
        if state.store is None:
            raise
        local = False
    state.metrics.cache_size.set(len(state.cache))
    if state.store is None:
        return
    try:
        stored = state.store.delete(workspace_id)
    except StoreUnavailableError as error:
        raise StoreUnavailableError(f"workspace {workspace_id!r} could not be dropped: {error}",
                                    error.retry_after_s) from None
    if not (local or stored):
        raise UnknownWorkspaceError(workspace_id, len(state.cache), f"neither on this worker nor in "
                                    f"{state.store.name}")
