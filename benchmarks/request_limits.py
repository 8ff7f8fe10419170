"""Memory and deadlines under the largest accepted requests: ``c2g-bench limits``.

For each kind of maximum-size request, a fresh ``c2g-serve`` (default settings) gets ``concurrency`` copies at
once over real HTTP; its resident memory (``/proc/<pid>/status`` VmRSS, sampled every few milliseconds) is
reported as the peak above the idle server and what is still held a second after the answers. Requests with a
``timeout_ms`` also report how far past it they answered (target: at most 100 ms).
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import httpx
import numpy as np

from service.app.requests import MAX_CHECK_CONFIGURATIONS, MAX_DEPTH_PIXELS, MAX_GOALS, MAX_PRIMITIVES
from service.workspace import MAX_POINTS

ROBOT = "gen3"
OPEN_SCENE = {"spheres": [{"center": [0.6, 0.0, 0.3], "radius": 0.1}]}
PLAN_TIMEOUT_MS = 100.0


@dataclass(frozen=True)
class KindResult:
    kind: str
    body_mb: float
    statuses: list[int]
    idle_rss_mb: float
    peak_above_idle_mb: float
    held_after_1s_mb: float
    wall_ms: list[float]
    timeout_ms: float | None

    @property
    def worst_overrun_ms(self) -> float | None:
        return None if self.timeout_ms is None else max(self.wall_ms) - self.timeout_ms


def _depth_body(rng: np.random.Generator) -> dict:
    width, height = 1280, MAX_DEPTH_PIXELS // 1280
    depth = np.round(rng.uniform(0.8, 1.5, width * height), 3)
    pose = [[0.0, 0.0, 1.0, -0.5], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.5], [0.0, 0.0, 0.0, 1.0]]
    return {"robot": ROBOT, "depth_image": {"width": width, "height": height, "depth_m": depth.tolist(), "fx": 600.0,
                                            "fy": 600.0, "cx": width / 2, "cy": height / 2, "camera_pose": pose}}


def _points_body(rng: np.random.Generator) -> dict:
    return {"robot": ROBOT, "points": np.round(rng.uniform(-1.5, 1.5, (MAX_POINTS, 3)), 4).tolist()}


def _boxes_body(rng: np.random.Generator) -> dict:
    centres = np.round(rng.uniform(-1.0, 1.0, (MAX_PRIMITIVES, 3)), 3)
    return {"robot": ROBOT, "boxes": [{"center": c.tolist(), "size": [0.05, 0.05, 0.05]} for c in centres]}


def _configurations(rng: np.random.Generator, count: int) -> list[list[float]]:
    return np.round(rng.uniform(-1.5, 1.5, (count, 7)), 4).tolist()


CACHED = {"id": "<created before the requests>"}


def _plan_body(rng: np.random.Generator) -> dict:
    return {"robot": ROBOT, "workspace": CACHED, "start": [0.0] * 7, "goals": _configurations(rng, MAX_GOALS),
            "options": {"timeout_ms": PLAN_TIMEOUT_MS}}


def _plan_inline_body(rng: np.random.Generator) -> dict:
    """A plan whose inline cloud is new to the server: building its workspace precedes the deadline check."""
    return {"robot": ROBOT, "workspace": {"points": np.round(rng.uniform(-1.5, 1.5, (20_000, 3)), 4).tolist()},
            "start": [0.0] * 7, "goal": [0.5] * 7, "options": {"timeout_ms": PLAN_TIMEOUT_MS}}


def _check_body(rng: np.random.Generator) -> dict:
    return {"robot": ROBOT, "workspace": CACHED, "configurations": _configurations(rng, MAX_CHECK_CONFIGURATIONS),
            "timeout_ms": PLAN_TIMEOUT_MS}


def _cost_body(rng: np.random.Generator) -> dict:
    return {"robot": ROBOT, "workspace": OPEN_SCENE, "starts": [[0.0] * 7], "goals": _configurations(rng, 100_000)}


KINDS: dict[str, tuple[str, Callable[[np.random.Generator], dict], float | None]] = {
    "depth-image": ("/workspaces", _depth_body, None),
    "points": ("/workspaces", _points_body, None),
    "boxes": ("/workspaces", _boxes_body, None),
    "plan-goals": ("/plan", _plan_body, PLAN_TIMEOUT_MS),
    "plan-inline-new": ("/plan", _plan_inline_body, PLAN_TIMEOUT_MS),
    "check": ("/check", _check_body, PLAN_TIMEOUT_MS),
    "cost": ("/cost", _cost_body, None),
}


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for pid {pid}")


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _start_server(port: int) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if not k.startswith("C2G_")}
    env.update(C2G_PORT=str(port), C2G_LOG_LEVEL="warning")
    process = subprocess.Popen([sys.executable, "-m", "service.app.cli"], env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"c2g-serve exited with {process.returncode} before it was ready")
        try:
            if httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=1).status_code == 200:
                return process
        except httpx.TransportError:
            time.sleep(0.2)
    process.kill()
    raise RuntimeError(f"c2g-serve did not become ready within 120 s: {process.communicate()[1][-2000:]!r}")


def measure_kind(kind: str, concurrency: int, seed: int) -> KindResult:
    """Send ``concurrency`` copies of the largest ``kind`` request at once to a fresh server; see the module doc."""
    path, make_body, timeout_ms = KINDS[kind]
    request = make_body(np.random.default_rng(seed))
    port = _free_port()
    server = _start_server(port)
    try:
        if request.get("workspace") is CACHED:  # requests by id: the workspace exists before they arrive
            created = httpx.post(f"http://127.0.0.1:{port}/workspaces", json={"robot": ROBOT, **OPEN_SCENE}, timeout=60)
            request = {**request, "workspace": {"id": created.json()["id"]}}
        body = json.dumps(request).encode()
        time.sleep(1.0)
        idle = _rss_mb(server.pid)
        peak, done = idle, threading.Event()

        def sample() -> None:
            nonlocal peak
            while not done.is_set():
                peak = max(peak, _rss_mb(server.pid))
                time.sleep(0.003)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()

        # one client each, connected before the clock starts: a new httpx client costs ~100 ms by itself
        clients = [httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=120) for _ in range(concurrency)]
        for client in clients:
            client.get("/healthz")

        def send(k: int) -> tuple[int, float]:
            began = time.perf_counter()
            response = clients[k].post(path, content=body, headers={"content-type": "application/json"})
            return response.status_code, (time.perf_counter() - began) * 1e3

        with ThreadPoolExecutor(concurrency) as pool:
            answers = list(pool.map(send, range(concurrency)))
        for client in clients:
            client.close()
        time.sleep(1.0)
        done.set()
        sampler.join()
        held = _rss_mb(server.pid) - idle
        if server.poll() is not None:
            raise RuntimeError(f"the server died during {kind} (exit {server.returncode})")
    finally:
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
    return KindResult(kind, round(len(body) / 1e6, 2), [a[0] for a in answers], round(idle, 1),
                      round(peak - idle, 1), round(held, 1), [round(a[1], 1) for a in answers], timeout_ms)


def run(kinds: list[str], concurrency: int, seed: int, json_path: Path | None) -> list[KindResult]:
    """Measure every kind, print a table, write JSON (figures only, no request bodies)."""
    results = []
    print(f"{'kind':<12} {'body MB':>8} {'statuses':<22} {'peak+ MB':>9} {'held MB':>8} {'worst ms':>9} {'overrun':>8}")
    for kind in kinds:
        result = measure_kind(kind, concurrency, seed)
        results.append(result)
        overrun = "" if result.worst_overrun_ms is None else f"{result.worst_overrun_ms:.0f}"
        print(f"{kind:<12} {result.body_mb:>8.2f} {','.join(map(str, result.statuses)):<22} "
              f"{result.peak_above_idle_mb:>9.0f} {result.held_after_1s_mb:>8.0f} {max(result.wall_ms):>9.0f} "
              f"{overrun:>8}")
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        records = [{**asdict(r), "worst_overrun_ms": r.worst_overrun_ms} for r in results]
        json_path.write_text(json.dumps({"robot": ROBOT, "concurrency": concurrency, "seed": seed,
                                         "results": records}, indent=2) + "\n")
    return results
