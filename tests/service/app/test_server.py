"""The real server: ``c2g-serve`` in a subprocess on a free port, over real HTTP."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

REPO_ROOT = Path(__file__).resolve().parents[3]
START_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 15.0


@dataclass(frozen=True)
class RunningServer:
    base_url: str
    process: subprocess.Popen
    log_path: Path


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
    env = {key: value for key, value in os.environ.items() if not key.startswith("C2G_")}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO_ROOT), env.get("PYTHONPATH")]))
    env.update(overrides)
    return env


def wait_until_healthy(process: subprocess.Popen, base_url: str, log_path: Path) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        if process.poll() is not None:
            output = log_path.read_text(errors="replace")
            pytest.fail(f"server exited with {process.returncode} before answering /healthz:\n{output}")
        try:
            if httpx.get(f"{base_url}/healthz", timeout=1.0).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    pytest.fail(f"server did not answer {base_url}/healthz within {START_TIMEOUT_S} s")


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningServer]:
    port = free_port()
    log_path = tmp_path_factory.mktemp("server") / "server.log"
    with log_path.open("w") as log:  # a file, not a pipe: a full pipe would block the server
        process = subprocess.Popen(
            serve_command(), cwd=REPO_ROOT, env=child_env(C2G_PORT=str(port), C2G_LOG_LEVEL="warning"),
            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        )
    try:
        wait_until_healthy(process, f"http://127.0.0.1:{port}", log_path)
        yield RunningServer(f"http://127.0.0.1:{port}", process, log_path)
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def test_real_server_serves_robots_over_http(server: RunningServer) -> None:
    base_url = server.base_url
    response = httpx.get(f"{base_url}/robots", timeout=5.0)
    assert response.status_code == 200
    assert response.json() == {"robots": ["planar2", "arm3", "gen3"]}

    response = httpx.get(f"{base_url}/robots/gen3", timeout=5.0)
    assert response.status_code == 200
    assert response.json()["dof"] == 7

    response = httpx.get(f"{base_url}/robots/nope", timeout=5.0)
    assert response.status_code == 404
    assert "expected one of: planar2, arm3, gen3" in response.json()["detail"]


def test_real_server_stops_cleanly_on_sigterm(server: RunningServer) -> None:
    server.process.send_signal(signal.SIGTERM)
    returncode = server.process.wait(timeout=STOP_TIMEOUT_S)
    # uvicorn shuts down gracefully, then newer releases re-raise the signal (exit status -SIGTERM).
    assert returncode in (0, -signal.SIGTERM), returncode
    assert "Traceback" not in server.log_path.read_text(errors="replace")


def test_invalid_port_is_rejected_before_serving() -> None:
    result = subprocess.run(
        serve_command(), cwd=REPO_ROOT, env=child_env(C2G_PORT="70000"),
        capture_output=True, text=True, timeout=60,
    )
    assert result.returncode != 0
    assert "port" in result.stderr
