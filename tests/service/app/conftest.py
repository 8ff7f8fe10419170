"""Real servers for the API tests: ``c2g-serve`` in a subprocess on a free 127.0.0.1 port.

``api_server`` (one per session) runs with small limits so that the limit tests stay cheap; ``launch_server``
starts others with their own ``C2G_*`` settings. Scenes: ``OPEN`` (planar2 plans succeed in ~50 ms) and
``BLOCKED`` (two circles confine joint 1 to one half-turn, so [0, 0] -> [3.1, 0] has no path and RRT-Connect
searches until the deadline: a plan that holds its slot for exactly timeout_ms).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

REPO_ROOT = Path(__file__).resolve().parents[3]
START_TIMEOUT_S = 90.0
STOP_TIMEOUT_S = 15.0
SUITE_SETTINGS = frozenset({"C2G_ROADMAP_REPAIR"})   # set for the whole suite by tests/conftest.py; servers keep it

OPEN = {"spheres": [{"center": [0.7, 0.7], "radius": 0.1}]}
OPEN_START, OPEN_GOAL = [0.0, 0.0], [2.0, -1.0]
BLOCKED = {"spheres": [{"center": [0.0, 0.3], "radius": 0.06}, {"center": [0.0, -0.3], "radius": 0.06}]}
BLOCKED_START, BLOCKED_GOAL = [0.0, 0.0], [3.1, 0.0]
API_LIMITS = {"C2G_MAX_POINTS": "5000", "C2G_MAX_BODY_BYTES": "200000", "C2G_CACHE_SIZE": "8",
              "C2G_MAX_CONCURRENT_PLANS": "4", "C2G_MAX_TIMEOUT_MS": "5000"}


@dataclass(frozen=True)
class RunningServer:
    base_url: str
    process: subprocess.Popen
    log_path: Path

    @property
    def ws_url(self) -> str:
        return self.base_url.replace("http://", "ws://")

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def serve_command() -> list[str]:
    """The ``c2g-serve`` console script of this interpreter's environment, else ``python -m``."""
    script = Path(sys.executable).parent / ("c2g-serve.exe" if os.name == "nt" else "c2g-serve")
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-m", "service.app.cli"]


def child_env(**overrides: str) -> dict[str, str]:
    """The environment with this checkout first on the path, so the server runs the code under test."""
    env = {key: value for key, value in os.environ.items()
           if not key.startswith("C2G_") or key in SUITE_SETTINGS}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO_ROOT), env.get("PYTHONPATH")]))
    env.setdefault("OMP_NUM_THREADS", "1")
    env.update(overrides)
    return env


def wait_until_ready(process: subprocess.Popen, base_url: str, log_path: Path, path: str = "/readyz") -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"server exited with {process.returncode} before answering {path}:\n"
                        f"{log_path.read_text(errors='replace')}")
        try:
            if httpx.get(f"{base_url}{path}", timeout=1.0).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    pytest.fail(f"server did not answer {base_url}{path} within {START_TIMEOUT_S} s")


def stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.fixture(scope="session")
def launch_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Callable[..., RunningServer]]:
    """``launch_server(C2G_X="...")`` -> a RunningServer, stopped at the end of the session."""
    processes: list[subprocess.Popen] = []

    def launch(command: list[str] | None = None, **settings: str) -> RunningServer:
        port = free_port()
        log_path = tmp_path_factory.mktemp("server") / "server.log"
        env = child_env(**{"C2G_PORT": str(port), "C2G_LOG_LEVEL": "warning", **settings})
        with log_path.open("w") as log:  # a file, not a pipe: a full pipe would block the server
            process = subprocess.Popen(command or serve_command(), cwd=REPO_ROOT, env=env, stdout=log,
                                       stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        processes.append(process)
        base_url = f"http://127.0.0.1:{port}"
        wait_until_ready(process, base_url, log_path, "/healthz")
        return RunningServer(base_url, process, log_path)

    yield launch
    for process in processes:
        stop(process)


@pytest.fixture(scope="session")
def api_server(launch_server) -> RunningServer:
    """The shared server of the API tests (small limits: see API_LIMITS)."""
    return launch_server(**API_LIMITS)


@pytest.fixture
def http(api_server: RunningServer) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=api_server.base_url, timeout=30.0) as client:
        yield client
