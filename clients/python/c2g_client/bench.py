"""Load benchmark of a running service: warm-cache ``POST /plan`` latency (p50/p95/p99, ms, end to end) and
throughput (plans/s) at several client concurrencies, plus the server's resident memory over time. Given several
base URLs (replicas sharing a workspace store), client k sends to URL k mod n; the workspace is created on the
first.

The load itself is sent with aiohttp, not the client's httpx: on a 2-core machine httpx's own cost per request
(about 1.8 ms against 0.4 ms for aiohttp, measured against a bare FastAPI route) was most of a fast plan's
measured latency and took CPU from the server it measured. For the same reason each query's body is encoded once,
and the load runs on uvloop where it is installed (it comes with the service's uvicorn[standard]): on this 2-core
machine asyncio's own loop and a ``json.dumps`` per request cost about a millisecond of a 1-client round trip."""

from __future__ import annotations

import asyncio
import contextlib
import json
import platform
import random
import statistics
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import aiohttp
import httpx

try:
    import uvloop
except ImportError:  # the client package alone does not need it
    uvloop = None

from c2g_client.client import C2GClient
from c2g_client.demo import random_configuration, random_obstacles


@dataclass
class LevelResult:
    clients: int
    duration_s: float
    requests: int
    plans_per_s: float
    p50_ms: float
    p95_ms: float
    p99_ms: float
    mean_ms: float
    statuses: dict[str, int]
    rejected_503: int
    errors: int = 0
    """Answers other than 200 and 503, and transport errors (the first few are in ``error_samples``)."""
    max_ms: float = 0.0
    error_samples: list[str] = field(default_factory=list)


@dataclass
class BenchReport:
    base_url: str
    robot: str
    planner_seen: dict[str, int]
    workspace_id: str
    queries: int
    timeout_ms: float
    inline_obstacles: bool
    pause_s: float
    levels: list[LevelResult] = field(default_factory=list)
    memory_mb: list[tuple[float, float]] = field(default_factory=list)  # (s since start, RSS MiB)
    client_host: str = field(default_factory=platform.node)
    base_urls: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def percentile(values: list[float], q: float) -> float:
    """The q-th percentile (0..100) by linear interpolation between order statistics."""
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    position = (len(ordered) - 1) * q / 100
    low = int(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def resident_memory_mb(client: httpx.Client) -> float | None:
    """The server's process_resident_memory_bytes (MiB) from /metrics, None if absent."""
    for line in client.get("/metrics").text.splitlines():
        if line.startswith("process_resident_memory_bytes "):
            return float(line.split()[1]) / 2**20
    return None


def prepare(client: C2GClient, robot: str, seed: int, queries: int, timeout_ms: float,
            inline: bool = False) -> tuple[str, list[dict]]:
    """A random scene (cached on the server) and ``queries`` plan bodies whose plans succeed in it; with
    ``inline`` the bodies carry the obstacles instead of the id (so any worker process can serve them)."""
    rng = random.Random(seed)
    info = client.robot(robot)
    obstacles = random_obstacles(info, rng)
    workspace = client.create_workspace(robot, **obstacles)
    bodies: list[dict] = []
    for _ in range(queries * 20):
        body = client.plan_request(robot, obstacles if inline else workspace, random_configuration(info, rng),
                                   random_configuration(info, rng), timeout_ms=timeout_ms)
        if client.send_plan(body).success:
            bodies.append(body)
        if len(bodies) == queries:
            break
    if not bodies:
        raise RuntimeError(f"no successful {robot} query found in {queries * 20} tries")
    return workspace.id, bodies


MAX_ERROR_SAMPLES = 5


async def run_level(base_urls: str | list[str], headers: dict, bodies: list[dict], clients: int, duration_s: float,
                    planners: dict[str, int], pause_s: float = 0.0) -> LevelResult:
    urls = [base_urls] if isinstance(base_urls, str) else list(base_urls)
    latencies: list[float] = []
    statuses: dict[str, int] = {}
    rejected = errors = 0
    error_samples: list[str] = []
    stop_at = time.perf_counter() + duration_s

    def failed(what: str) -> None:
        nonlocal errors
        errors += 1
        if len(error_samples) < MAX_ERROR_SAMPLES:
            error_samples.append(what)

    payloads = [json.dumps(body).encode() for body in bodies]  # encoded once, not in the timed loop
    json_header = {"Content-Type": "application/json"}

    async def worker(index: int, http: aiohttp.ClientSession, url: str) -> None:
        nonlocal rejected
        k = index
        while time.perf_counter() < stop_at:
            payload = payloads[k % len(payloads)]
            k += clients
            began = time.perf_counter()
            try:
                async with http.post(f"{url}/plan", data=payload, headers=json_header) as response:
                    status, retry_after = response.status, response.headers.get("retry-after", "1")
                    text = await response.text()
            except (aiohttp.ClientError, TimeoutError) as error:
                failed(f"{url}: {type(error).__name__}: {error}")
                await asyncio.sleep(0.1)
                continue
            elapsed_ms = (time.perf_counter() - began) * 1e3
            if status == 503:
                rejected += 1
                await asyncio.sleep(float(retry_after) / 10)
                continue
            if status != 200:
                failed(f"{url}: {status} {text[:200]}")
                continue
            result = json.loads(text)
            latencies.append(elapsed_ms)
            statuses[result["status"]] = statuses.get(result["status"], 0) + 1
            planners[result["planner"]] = planners.get(result["planner"], 0) + 1
            if pause_s:
                await asyncio.sleep(pause_s)

    began = time.perf_counter()
    connector = aiohttp.TCPConnector(limit=clients)  # one kept-alive connection per client
    async with aiohttp.ClientSession(connector=connector, headers=headers,
                                     timeout=aiohttp.ClientTimeout(total=60.0)) as http:
        urls = [url.rstrip("/") for url in urls]
        await asyncio.gather(*(worker(i, http, urls[i % len(urls)]) for i in range(clients)))
    elapsed = time.perf_counter() - began
    return LevelResult(clients, round(elapsed, 3), len(latencies), round(len(latencies) / elapsed, 2),
                       round(percentile(latencies, 50), 2), round(percentile(latencies, 95), 2),
                       round(percentile(latencies, 99), 2), round(statistics.fmean(latencies), 2) if latencies else 0,
                       statuses, rejected, errors, round(max(latencies, default=0.0), 2), error_samples)


def run_benchmark(base_url: str | list[str], api_key: str | None, robot: str, levels: list[int], duration_s: float,
                  queries: int = 50, timeout_ms: float = 1000.0, seed: int = 0,
                  memory_interval_s: float = 1.0, inline: bool = False, pause_s: float = 0.0) -> BenchReport:
    """Prepare a warm workspace and successful queries (on the first URL), then load the server(s) at each
    concurrency level (``pause_s`` between a client's requests: a soak test at a chosen rate rather than a
    flat-out one); memory is sampled on the first URL."""
    urls = [base_url] if isinstance(base_url, str) else list(base_url)
    base_url = urls[0]
    with C2GClient(base_url, api_key) as client:
        workspace_id, bodies = prepare(client, robot, seed, queries, timeout_ms, inline)
        report = BenchReport(base_url, robot, {}, workspace_id, len(bodies), timeout_ms, inline, pause_s,
                             base_urls=urls)
        started = time.perf_counter()
        memory_http = httpx.Client(base_url=base_url, headers=client.headers, timeout=10.0)

        async def sample_memory(done: asyncio.Event) -> None:
            while not done.is_set():
                rss = await asyncio.to_thread(resident_memory_mb, memory_http)
                if rss is not None:
                    report.memory_mb.append((round(time.perf_counter() - started, 2), round(rss, 1)))
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(done.wait(), memory_interval_s)

        async def main() -> None:
            done = asyncio.Event()
            sampler = asyncio.create_task(sample_memory(done))
            for clients in levels:
                report.levels.append(await run_level(urls, client.headers, bodies, clients, duration_s,
                                                     report.planner_seen, pause_s))
            done.set()
            await sampler

        try:
            (uvloop.run if uvloop is not None else asyncio.run)(main())
        finally:
            memory_http.close()
    return report


def format_report(report: BenchReport) -> str:
    lines = [f"c2g /plan load benchmark: robot {report.robot}, {report.queries} warm queries, workspace "
             f"{report.workspace_id}{' (sent inline)' if report.inline_obstacles else ''}, planners "
             f"{report.planner_seen}" + (f", spread over {len(report.base_urls)} URLs"
                                         if len(report.base_urls) > 1 else ""),
             f"{'clients':>7} {'plans/s':>8} {'p50 ms':>8} {'p95 ms':>8} {'p99 ms':>8} {'max ms':>8} {'n':>6} "
             f"{'503':>5} {'errors':>6}"]
    for level in report.levels:
        lines.append(f"{level.clients:>7} {level.plans_per_s:>8.1f} {level.p50_ms:>8.1f} {level.p95_ms:>8.1f} "
                     f"{level.p99_ms:>8.1f} {level.max_ms:>8.1f} {level.requests:>6} {level.rejected_503:>5} "
                     f"{level.errors:>6}")
        lines.extend(f"  error: {sample}" for sample in level.error_samples)
    if report.memory_mb:
        values = [rss for _, rss in report.memory_mb]
        lines.append(f"server RSS: first {values[0]:.1f} MiB, last {values[-1]:.1f} MiB, max {max(values):.1f} MiB "
                     f"over {report.memory_mb[-1][0]:.0f} s ({len(values)} samples)")
        tail = values[len(values) // 2:]
        if len(tail) >= 2:
            lines.append(f"second half: {min(tail):.1f} to {max(tail):.1f} MiB")
    return "\n".join(lines)
