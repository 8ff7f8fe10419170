"""The shared workspace store with a real Redis (Debian's ``redis-server``, started here on a free port): replicas
and workers that share workspace ids, TTL expiry, weights of another model version, corrupt records, and Redis
killed and restarted under load. The servers serve planar2 only (the fastest to start and plan)."""

from __future__ import annotations

import asyncio
import json
import shutil
import subprocess
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import httpx
import numpy as np
import pytest
import redis
import websockets
from c2g_client import C2GClient
from c2g_client.bench import run_benchmark
from c2g_client.errors import C2GBusyError
from prometheus_client.parser import text_string_to_metric_families

from service.app.metrics import ServiceMetrics
from service.app.planning import create_workspace
from service.app.requests import WorkspaceSpec
from service.app.roadmap_record import RoadmapRecord, decode_roadmap_record, encode_roadmap_record
from service.app.settings import ServiceSettings
from service.app.shared_workspaces import EDGE_PASS_WAIT_S, _roadmap_edges, find_workspace
from service.app.state import build_state
from service.app.workspace_record import decode_record, encode_record
from service.app.workspace_store import WorkspaceStore
from service.model.runtime import GeneratedWeights
from service.planner.roadmap_repair import LaterEdgePass, roadmap_fingerprint
from service.roadmap import kernels

from .conftest import (
    OPEN,
    OPEN_GOAL,
    OPEN_START,
    REPO_ROOT,
    RunningServer,
    child_env,
    free_port,
    serve_command,
    stop,
)

REDIS_SERVER = shutil.which("redis-server")
pytestmark = [pytest.mark.skipif(REDIS_SERVER is None, reason="redis-server is not installed (bash "
                                 "tools/install_redis.sh installs Debian's package)"),
              pytest.mark.xdist_group("redis")]
TTL_S, SHORT_TTL_S = 600, 2
FIRST_START_TIMEOUT_S = 300.0  # a cold numba cache on a loaded 2-core machine


@dataclass
class RedisServer:
    """``redis-server`` without persistence on ``port``; ``kill`` and ``start`` again (empty, like a restart)."""

    port: int
    log_path: Path
    process: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self) -> None:
        with self.log_path.open("a") as log:
            self.process = subprocess.Popen([REDIS_SERVER, "--port", str(self.port), "--bind", "127.0.0.1",
                                             "--save", "", "--appendonly", "no"], stdout=log,
                                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        client = self.client()
        deadline = time.monotonic() + 10
        while True:
            try:
                client.ping()
                return
            except redis.ConnectionError:
                if time.monotonic() > deadline or self.process.poll() is not None:
                    pytest.fail(f"redis-server did not start:\n{self.log_path.read_text()}")
                time.sleep(0.05)

    def kill(self) -> None:
        self.process.kill()
        self.process.wait()

    def client(self) -> redis.Redis:
        return redis.Redis(port=self.port, socket_timeout=2)


@dataclass
class Replicas:
    a: RunningServer  # creates workspaces
    b: RunningServer  # plans in them by id; C2G_WORKSPACE_TTL_S=2 for what it stores
    workers: RunningServer  # C2G_WORKERS=2


@pytest.fixture(scope="module")
def redis_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RedisServer]:
    server = RedisServer(free_port(), tmp_path_factory.mktemp("redis") / "redis.log")
    server.start()
    yield server
    if server.process.poll() is None:
        server.kill()


@pytest.fixture(scope="module")
def replicas(redis_server: RedisServer, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Replicas]:
    """Three servers (four processes) sharing the Redis, started together (each takes seconds)."""
    store = tmp_path_factory.mktemp("store")
    shutil.copytree(REPO_ROOT / "model_store" / "planar2", store / "planar2")
    common = {"C2G_REDIS_URL": redis_server.url, "C2G_WORKSPACE_TTL_S": str(TTL_S), "C2G_MODEL_STORE": str(store),
              "C2G_LOG_LEVEL": "warning", "C2G_MAX_TIMEOUT_MS": "5000"}
    variants = [{}, {"C2G_WORKSPACE_TTL_S": str(SHORT_TTL_S)}, {"C2G_WORKERS": "2"}]
    started: list[RunningServer] = []

    def launch(variant: dict[str, str]) -> RunningServer:
        port = free_port()
        log_path = tmp_path_factory.mktemp("replica") / "server.log"
        with log_path.open("w") as log:
            process = subprocess.Popen(serve_command(), cwd=REPO_ROOT, stdout=log, stderr=subprocess.STDOUT,
                                       env=child_env(**{**common, **variant, "C2G_PORT": str(port)}),
                                       stdin=subprocess.DEVNULL)
        started.append(RunningServer(f"http://127.0.0.1:{port}", process, log_path))
        return started[-1]

    try:  # the first alone: on a fresh checkout it compiles the numba kernels into their cache, which the rest load
        first = launch(variants[0])
        _wait_ready(first, FIRST_START_TIMEOUT_S)
        for variant in variants[1:]:
            launch(variant)
        for server in started[1:]:
            _wait_ready(server, FIRST_START_TIMEOUT_S)
        yield Replicas(*started)
    finally:
        for server in started:
            stop(server.process)


def _wait_ready(server: RunningServer, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if server.process.poll() is not None:
            pytest.fail(f"server exited with {server.process.returncode}:\n{server.log()}")
        try:
            if httpx.get(f"{server.base_url}/readyz", timeout=2.0).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    pytest.fail(f"server did not answer {server.base_url}/readyz within {timeout_s} s:\n{server.log()}")


def _create(server: RunningServer, spheres: list[dict]) -> str:
    response = httpx.post(f"{server.base_url}/workspaces", json={"robot": "planar2", "spheres": spheres},
                          timeout=30)
    assert response.status_code in (200, 201), response.text
    return response.json()["id"]


def _plan(server: RunningServer, workspace: dict, timeout_s: float = 30) -> httpx.Response:
    return httpx.post(f"{server.base_url}/plan", json={"robot": "planar2", "workspace": workspace,
                                                        "start": OPEN_START, "goal": OPEN_GOAL}, timeout=timeout_s)


def _circle(x: float, y: float, r: float = 0.08) -> list[dict]:
    return [{"center": [x, y], "radius": r}]


def _metric(server: RunningServer, name: str, **labels: str) -> float:
    text = httpx.get(f"{server.base_url}/metrics", timeout=10).text
    return sum(s.value for family in text_string_to_metric_families(text) for s in family.samples
               if s.name == name and all(s.labels.get(k) == v for k, v in labels.items()))


def _record_version(redis_server: RedisServer, workspace_id: str) -> str:
    return decode_record(redis_server.client().get(f"c2g:workspace:{workspace_id}"), workspace_id).model_version


def _ready(server: RunningServer) -> dict:
    return httpx.get(f"{server.base_url}/readyz", timeout=10).json()


def test_a_workspace_created_on_one_replica_plans_on_another(replicas: Replicas, redis_server: RedisServer) -> None:
    workspace = _create(replicas.a, _circle(0.7, 0.7))
    ttl = redis_server.client().ttl(f"c2g:workspace:{workspace}")
    assert TTL_S - 30 <= ttl <= TTL_S  # C2G_WORKSPACE_TTL_S
    here, there = _plan(replicas.a, {"id": workspace}), _plan(replicas.b, {"id": workspace})
    assert there.status_code == 200, there.text
    assert there.json()["status"] == here.json()["status"] == "success"
    assert there.json()["predicted_cost"] == here.json()["predicted_cost"]  # the same weights
    assert _metric(replicas.b, "c2g_workspace_store_fetches_total", result="hit") == 1
    assert httpx.get(f"{replicas.b.base_url}/workspaces/{workspace}", timeout=10).json()["cached"] is True
    store = _ready(replicas.b)["workspace_store"]
    assert (store["backend"], store["state"], store["url"]) == ("redis", "up", redis_server.url)

    report = run_benchmark([replicas.a.base_url, replicas.b.base_url], None, "planar2", [2], 1.0, queries=4)
    assert report.base_urls == [replicas.a.base_url, replicas.b.base_url]
    assert report.levels[0].errors == 0 and report.levels[0].requests > 0
    assert _metric(replicas.b, "c2g_workspace_store_fetches_total", result="hit") == 2  # the bench's workspace

    assert httpx.delete(f"{replicas.b.base_url}/workspaces/{workspace}", timeout=10).status_code == 204
    assert redis_server.client().exists(f"c2g:workspace:{workspace}") == 0
    gone = _plan(replicas.workers, {"id": workspace})
    assert gone.status_code == 404 and "nor in the shared workspace store" in gone.json()["detail"]


def test_two_workers_share_ids_and_their_metrics_add_up(replicas: Replicas) -> None:
    workspace = _create(replicas.a, _circle(-0.6, 0.6))
    before = _metric(replicas.workers, "c2g_http_requests_total", route="/plan", method="POST", status="200")
    with httpx.Client(base_url=replicas.workers.base_url, timeout=30) as http:
        body = {"robot": "planar2", "workspace": {"id": workspace}, "start": OPEN_START, "goal": OPEN_GOAL}
        answers = [http.post("/plan", json=body) for _ in range(8)]
    assert [a.status_code for a in answers] == [200] * 8
    assert {a.json()["status"] for a in answers} == {"success"}
    after = _metric(replicas.workers, "c2g_http_requests_total", route="/plan", method="POST", status="200")
    assert after - before == 8  # summed over both workers, whichever answers the scrape
    fetched = _metric(replicas.workers, "c2g_workspace_store_fetches_total", result="hit")
    assert 1 <= fetched <= 2  # once per worker that served one
    assert _metric(replicas.workers, "process_resident_memory_bytes") == 0  # one process's share: left out


def test_weights_of_another_model_version_are_encoded_again_never_served(replicas: Replicas,
                                                                        redis_server: RedisServer) -> None:
    """What the store holds after a model upgrade: a valid record whose weights another model generated."""
    served = _ready(replicas.a)["models"]["planar2"]
    workspace = _create(replicas.a, _circle(0.6, -0.7))
    expected = _plan(replicas.a, {"id": workspace}).json()["predicted_cost"]
    key, client = f"c2g:workspace:{workspace}", redis_server.client()
    record = decode_record(client.get(key), workspace)
    assert record.model_version == served
    foreign = GeneratedWeights(record.weights.centres + 0.5, record.weights.inverse_widths * 2)
    client.set(key, encode_record(replace(record, model_version="0123456789abcdef", weights=foreign)))
    answer = _plan(replicas.b, {"id": workspace})
    assert answer.status_code == 200 and answer.json()["predicted_cost"] == pytest.approx(expected, rel=1e-9)
    assert _metric(replicas.b, "c2g_workspace_store_fetches_total", result="stale") == 1
    stored = decode_record(client.get(key), workspace)  # encoded again and stored again
    assert stored.model_version == served
    np.testing.assert_array_equal(stored.weights.centres, record.weights.centres)


def test_corrupt_or_foreign_data_under_a_key_is_refused(replicas: Replicas, redis_server: RedisServer) -> None:
    workspace, another = _create(replicas.a, _circle(-0.7, -0.6)), _create(replicas.a, _circle(-0.5, -0.8))
    client, key = redis_server.client(), f"c2g:workspace:{workspace}"
    flipped = bytearray(client.get(key))
    flipped[-1] ^= 0xFF
    for bad, reason in ((bytes(flipped), "checksum mismatch"), (b"\x80\x04\x95 a pickle", "no record header"),
                        (client.get(f"c2g:workspace:{another}"), "stored under")):
        client.set(key, bad)
        answer = _plan(replicas.b, {"id": workspace})
        assert answer.status_code == 404, answer.text
        assert "holds no valid record" in answer.json()["detail"] and reason in answer.json()["detail"]
    assert _metric(replicas.b, "c2g_workspace_store_fetches_total", result="corrupt") == 3
    assert _plan(replicas.b, {"spheres": _circle(-0.7, -0.6)}).json()["status"] == "success"  # built inline
    assert _record_version(redis_server, workspace) == _ready(replicas.b)["models"]["planar2"]  # stored again


def test_a_workspace_expires_after_its_ttl_unless_used(replicas: Replicas, redis_server: RedisServer) -> None:
    workspace = _create(replicas.b, _circle(0.8, 0.2))
    assert 0 < redis_server.client().ttl(f"c2g:workspace:{workspace}") <= SHORT_TTL_S
    time.sleep(SHORT_TTL_S + 0.5)
    expired = _plan(replicas.a, {"id": workspace})
    assert expired.status_code == 404 and "C2G_WORKSPACE_TTL_S" in expired.json()["detail"]
    assert _plan(replicas.b, {"id": workspace}).status_code == 200  # still cached where it was made...
    assert _plan(replicas.a, {"id": workspace}).status_code == 200  # ...which stored it again on that use


async def _stream_once(server, workspace: dict) -> dict:
    """The first answer of /plan/stream on ``server`` to one planar2 plan in ``workspace``."""
    async with websockets.connect(f"{server.ws_url}/plan/stream") as ws:
        await ws.send(json.dumps({"request_id": "r", "robot": "planar2", "workspace": workspace, "start": OPEN_START,
                                  "goal": OPEN_GOAL}))
        return json.loads(await asyncio.wait_for(ws.recv(), timeout=10))


def test_redis_killed_and_restarted_under_load(replicas: Replicas, redis_server: RedisServer) -> None:
    """No 5xx but 503 (Retry-After) for ids only Redis could know; inline and local plans go on; recovery."""
    known = _create(replicas.a, _circle(0.3, 0.8))
    assert _plan(replicas.b, {"id": known}).status_code == 200  # now cached on b too
    statuses: list[int] = []
    done = threading.Event()

    def load() -> None:  # by id (cached locally) and inline, on b, all along
        with httpx.Client(base_url=replicas.b.base_url, timeout=30) as http:
            while not done.is_set():
                for workspace in ({"id": known}, OPEN):
                    statuses.append(http.post("/plan", json={"robot": "planar2", "workspace": workspace,
                                                            "start": OPEN_START, "goal": OPEN_GOAL}).status_code)

    loader = threading.Thread(target=load)
    loader.start()
    try:
        time.sleep(0.3)
        redis_server.kill()
        unshared = _create(replicas.a, _circle(-0.2, 0.8))  # built on a, which cannot store it now
        began = time.perf_counter()
        answer = _plan(replicas.b, {"id": unshared}, timeout_s=5)
        assert time.perf_counter() - began < 2  # no hang: bounded timeouts, then the store is skipped
        assert answer.status_code == 503 and answer.headers["retry-after"] == "1"
        assert "shared workspace store (Redis at" in answer.json()["detail"]
        assert httpx.get(f"{replicas.b.base_url}/healthz", timeout=5).status_code == 200
        ready = _ready(replicas.b)
        assert ready["status"] == "ready" and ready["workspace_store"]["state"] == "unavailable"
        with C2GClient(replicas.b.base_url, max_retries=5, max_retry_wait_s=1.5) as client:
            began = time.perf_counter()
            with pytest.raises(C2GBusyError, match="unreachable"):
                client.plan("planar2", unshared, OPEN_START, OPEN_GOAL)
            assert 0.9 < time.perf_counter() - began < 4  # one retry after 1 s, then the wait budget is spent
        streamed = asyncio.run(_stream_once(replicas.b, {"id": unshared}))  # the stream says the same
        assert (streamed["type"], streamed["status_code"], streamed["retry_after_s"]) == ("error", 503, 1)
        assert "shared workspace store" in streamed["detail"]

        came_back: list[object] = []

        def come_back() -> None:  # Redis returns (empty); a's next use of the workspace stores it again
            try:
                time.sleep(0.5)
                redis_server.start()
                deadline = time.monotonic() + 10
                while _ready(replicas.a)["workspace_store"]["state"] != "up" and time.monotonic() < deadline:
                    time.sleep(0.1)
                came_back.append(_plan(replicas.a, {"id": unshared}).status_code)
            except BaseException as error:  # reported by the main thread
                came_back.append(error)

        restarter = threading.Thread(target=come_back)
        restarter.start()
        with C2GClient(replicas.b.base_url, max_retries=20, max_retry_wait_s=20) as client:
            try:
                assert client.plan("planar2", unshared, OPEN_START, OPEN_GOAL).status == "success"  # after retries
            finally:
                restarter.join()
                assert came_back == [200], came_back
        assert _ready(replicas.b)["workspace_store"]["state"] == "up"
    finally:
        done.set()
        loader.join()
    assert statuses and set(statuses) == {200}, sorted(set(statuses))


def _counter(metrics, family: str, **labels: str) -> float:
    return sum(s.value for f in metrics.registry.collect() for s in f.samples
               if s.name == f"{family}_total" and all(s.labels.get(k) == v for k, v in labels.items()))


def _wait_for(condition, timeout_s: float = 10.0) -> None:
    """Wait until ``condition()`` holds: the invalidation thread counts a write just after the store has it."""
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.01)


def _wait_for_key(redis_server: RedisServer, key: str, timeout_s: float = 60.0) -> bytes:
    deadline = time.monotonic() + timeout_s
    while (data := redis_server.client().get(key)) is None:
        assert time.monotonic() < deadline, f"{key} was never stored"
        time.sleep(0.05)
    return data


def test_a_replica_that_fetches_a_workspace_reuses_its_roadmap_edge_pass(redis_server: RedisServer, tmp_path,
                                                                          monkeypatch) -> None:
    """Two gen3 service states in this process (real scenes, the shipped roadmap, the real Redis): the creating one
    stores its edge pass once its invalidation is done; the other takes it with the fetched workspace and gets the
    same validity without an edge pass of its own; a corrupt roadmap record is refused, computed again and replaced."""
    monkeypatch.setenv("C2G_ROADMAP_REPAIR", "1")
    shutil.copytree(REPO_ROOT / "model_store" / "gen3", tmp_path / "gen3")
    settings = ServiceSettings(model_store=str(tmp_path), redis_url=redis_server.url, workspace_ttl_s=TTL_S)
    creator, fetcher = build_state(settings, ServiceMetrics()), build_state(settings, ServiceMetrics())
    try:
        spec = WorkspaceSpec(boxes=[{"center": [0.45, 0.1, 0.35], "size": [0.2, 0.2, 0.3]},
                                    {"center": [-0.3, 0.4, 0.5], "size": [0.15, 0.3, 0.2]}])
        created = create_workspace(creator, "gen3", spec).entry
        key = WorkspaceStore.roadmap_key(created.id)
        _wait_for_key(redis_server, key)
        computed = created.scene.roadmap.validity(60.0)
        assert redis_server.client().ttl(key) > TTL_S - 60
        _wait_for(lambda: _counter(creator.metrics, "c2g_roadmap_store_writes", result="stored") > 0)
        assert _counter(creator.metrics, "c2g_roadmap_store_writes", result="stored") == 1

        fetched = find_workspace(fetcher, created.id).scene
        reused = fetched.roadmap.validity(60.0)
        assert fetched.roadmap.edges_reused
        for name in ("vertex_free", "vertex_bounds", "edge_status", "edge_evaluated"):
            np.testing.assert_array_equal(getattr(reused, name), getattr(computed, name))
        assert _counter(fetcher.metrics, "c2g_roadmap_store_fetches", result="hit") == 1
        redis_server.client().expire(key, 5)  # a use renews both keys' TTL
        assert fetcher.store.touch(created.id) and redis_server.client().ttl(key) > TTL_S - 60

        # fetched right after its creation, before the edge pass is stored: asked for again once the record is
        # EDGE_PASS_WAIT_S old (computed here only if still missing then); an old record's missing one: computed
        racing = create_workspace(creator, "gen3", WorkspaceSpec(boxes=[{"center": [0.35, 0.35, 0.6],
                                                                         "size": [0.1, 0.1, 0.5]}])).entry
        later = _roadmap_edges(fetcher, racing.id, racing.scene.robot, None, time.time())
        assert isinstance(later, LaterEdgePass) and 0.5 < later.wait_s <= EDGE_PASS_WAIT_S
        assert _roadmap_edges(fetcher, racing.id, racing.scene.robot, None, time.time() - 10) is None
        raced = find_workspace(fetcher, racing.id).scene  # the record is fresh: the roadmap waits for the creator's
        np.testing.assert_array_equal(raced.roadmap.validity(60.0).edge_status,
                                      racing.scene.roadmap.validity(60.0).edge_status)
        _wait_for_key(redis_server, WorkspaceStore.roadmap_key(racing.id))
        status, _ = later.fetch()
        np.testing.assert_array_equal(status, racing.scene.roadmap.validity(0.0).edge_status)

        other = create_workspace(creator, "gen3", WorkspaceSpec(boxes=[{"center": [0.4, -0.3, 0.3],
                                                                        "size": [0.25, 0.1, 0.4]}])).entry
        other_key = WorkspaceStore.roadmap_key(other.id)
        _wait_for_key(redis_server, other_key)
        redis_server.client().set(other_key, b"C2GRME1\n" + b"\0" * 64)  # corrupt: refused, never decoded
        refetched = find_workspace(fetcher, other.id).scene
        assert refetched.roadmap.validity(60.0) is not None and not refetched.roadmap.edges_reused
        assert _counter(fetcher.metrics, "c2g_roadmap_store_fetches", result="corrupt") == 1
        deadline = time.monotonic() + 30
        while _counter(fetcher.metrics, "c2g_roadmap_store_writes", result="stored") < 1 + (  # stored again, valid
                not raced.roadmap.edges_reused):
            assert time.monotonic() < deadline
            time.sleep(0.05)
        stored = decode_roadmap_record(redis_server.client().get(other_key), other.id,
                                       roadmap_fingerprint(refetched.robot))
        np.testing.assert_array_equal(stored.edge_status, refetched.roadmap.validity(0.0).edge_status)
        assert fetcher.store.delete(other.id) and redis_server.client().get(other_key) is None

        # a well-formed edge pass that does not fit this workspace's vertex pass (an edge free though one of its
        # ends collides): refused, computed again and replaced with the one computed here
        misfit = create_workspace(creator, "gen3", WorkspaceSpec(boxes=[{"center": [-0.4, -0.3, 0.4],
                                                                         "size": [0.2, 0.2, 0.4]}])).entry
        misfit_key = WorkspaceStore.roadmap_key(misfit.id)
        _wait_for_key(redis_server, misfit_key)
        right = misfit.scene.roadmap.validity(60.0)
        edges = len(misfit.scene.roadmap.roadmap.edges)
        wrong = right.edge_status[:edges].copy()
        wrong[np.flatnonzero(wrong == kernels.BLOCKED_ENDPOINT)[0]] = kernels.FREE
        fingerprint = roadmap_fingerprint(misfit.scene.robot)
        redis_server.client().set(misfit_key, encode_roadmap_record(RoadmapRecord(
            misfit.id, fingerprint, wrong, right.edge_evaluated[:edges].copy())), ex=TTL_S)
        refitted = find_workspace(fetcher, misfit.id).scene
        assert refitted.roadmap.validity(60.0) is not None and not refitted.roadmap.edges_reused
        deadline = time.monotonic() + 30
        while not np.array_equal(decode_roadmap_record(redis_server.client().get(misfit_key), misfit.id,
                                                       fingerprint).edge_status, right.edge_status[:edges]):
            assert time.monotonic() < deadline, "the refused edge pass was not replaced"
            time.sleep(0.05)
    finally:
        creator.close()
        fetcher.close()
