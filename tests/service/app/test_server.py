"""The real server: ``c2g-serve`` in a subprocess on a free port, over real HTTP; start-up model checks."""

from __future__ import annotations

import shutil
import signal
import subprocess
import time
from pathlib import Path

import httpx
import pytest

from service.model.manifest import file_sha256

from .conftest import REPO_ROOT, RunningServer, child_env, serve_command

SHIPPED = REPO_ROOT / "model_store"


def test_real_server_serves_robots_over_http(api_server: RunningServer) -> None:
    base_url = api_server.base_url
    response = httpx.get(f"{base_url}/robots", timeout=5.0)
    assert response.status_code == 200
    assert response.json() == {"robots": ["planar2", "arm3", "gen3"]}

    response = httpx.get(f"{base_url}/robots/gen3", timeout=5.0)
    assert response.status_code == 200
    assert response.json()["dof"] == 7

    response = httpx.get(f"{base_url}/robots/nope", timeout=5.0)
    assert response.status_code == 404
    assert "expected one of: planar2, arm3, gen3" in response.json()["detail"]


def test_readyz_and_models_report_the_verified_store(api_server: RunningServer) -> None:
    ready = httpx.get(f"{api_server.base_url}/readyz", timeout=5.0).json()
    models = httpx.get(f"{api_server.base_url}/models", timeout=5.0).json()
    served = sorted(d.name for d in SHIPPED.iterdir() if (d / "manifest.json").is_file())
    assert ready["status"] == "ready"
    assert sorted(ready["models"]) == served == sorted(m["robot"] for m in models["models"])
    assert sorted(ready["robots_without_model"]) == sorted({"planar2", "arm3", "gen3"} - set(served))
    planar2 = next(m for m in models["models"] if m["robot"] == "planar2")
    assert planar2["manifest"]["files"]["encoder.onnx"] == file_sha256(SHIPPED / "planar2" / "encoder.onnx")
    assert planar2["version"] == ready["models"]["planar2"]
    robot = httpx.get(f"{api_server.base_url}/robots/planar2", timeout=5.0).json()
    assert robot["model_version"] == planar2["version"]


def test_a_store_without_models_is_ready_and_plans_with_rrtconnect(launch_server, tmp_path: Path) -> None:
    for robot in ("planar2", "arm3", "gen3"):  # the robots' definitions (robot.urdf, robot.json), no models
        (tmp_path / robot).mkdir()
        for name in ("robot.urdf", "robot.json"):
            shutil.copyfile(SHIPPED / robot / name, tmp_path / robot / name)
    server = launch_server([*serve_command(), "--model-store", str(tmp_path)])  # the flag, not C2G_MODEL_STORE
    ready = httpx.get(f"{server.base_url}/readyz", timeout=5.0).json()
    assert ready == {"status": "ready", "models": {}, "robots_without_model": ["planar2", "arm3", "gen3"],
                     "workspace_store": {"backend": "local", "state": "up", "url": None, "error": None}}
    robot = httpx.get(f"{server.base_url}/robots/planar2", timeout=5.0).json()
    assert (robot["model_version"], robot["planner"]) == (None, "rrtconnect")
    body = {"robot": "planar2", "workspace": {"spheres": [{"center": [0.7, 0.7], "radius": 0.1}]},
            "start": [0.0, 0.0], "goal": [2.0, -1.0], "options": {"timeout_ms": 2000}}
    result = httpx.post(f"{server.base_url}/plan", json=body, timeout=30.0).json()
    assert (result["status"], result["planner"], result["predicted_cost"]) == ("success", "rrtconnect", None)


def test_several_workers_each_serve_inline_workspaces(launch_server) -> None:
    server = launch_server(C2G_WORKERS="2")
    body = {"robot": "planar2", "workspace": {"spheres": [{"center": [0.7, 0.7], "radius": 0.1}]},
            "start": [0.0, 0.0], "goal": [2.0, -1.0]}
    with httpx.Client(base_url=server.base_url, timeout=30.0) as client:
        assert client.get("/readyz").json()["status"] == "ready"
        results = [client.post("/plan", json=body).json() for _ in range(6)]
    assert {r["status"] for r in results} == {"success"}
    assert len({r["workspace_id"] for r in results}) == 1  # the same id on every worker


def test_refuses_to_start_naming_a_tampered_model_file(tmp_path: Path) -> None:
    shutil.copytree(SHIPPED / "planar2", tmp_path / "planar2")
    head = tmp_path / "planar2" / "head.npz"
    head.write_bytes(head.read_bytes() + b"tampered")
    result = subprocess.run(serve_command(), cwd=REPO_ROOT, env=child_env(C2G_MODEL_STORE=str(tmp_path)),
                            capture_output=True, text=True, timeout=90)
    assert result.returncode != 0
    assert "refusing to start" in result.stderr
    assert f"{head}: sha256" in result.stderr
    assert "does not match the manifest" in result.stderr


def test_refuses_to_start_without_a_model_store(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere"
    result = subprocess.run(serve_command(), cwd=REPO_ROOT, env=child_env(C2G_MODEL_STORE=str(missing)),
                            capture_output=True, text=True, timeout=90)
    assert result.returncode != 0
    assert f"model store {missing} is not a directory" in result.stderr


def test_real_server_stops_cleanly_on_sigterm(launch_server) -> None:
    server = launch_server()
    server.process.send_signal(signal.SIGTERM)
    returncode = server.process.wait(timeout=15)
    # uvicorn shuts down gracefully, then newer releases re-raise the signal (exit status -SIGTERM).
    assert returncode in (0, -signal.SIGTERM), returncode
    assert "Traceback" not in server.log()


def test_the_access_log_has_a_line_per_request(launch_server) -> None:
    server = launch_server(C2G_LOG_LEVEL="info")
    with httpx.Client(base_url=server.base_url, timeout=10) as client:
        assert client.get("/readyz").status_code == 200
        assert client.get("/robots/nowhere").status_code == 404
    time.sleep(0.2)
    log = server.log()
    assert '"GET /readyz HTTP/1.1" 200' in log and '"GET /robots/nowhere HTTP/1.1" 404' in log


def test_the_access_log_can_be_turned_off(launch_server) -> None:
    server = launch_server(C2G_LOG_LEVEL="info", C2G_ACCESS_LOG="false")
    assert httpx.get(f"{server.base_url}/readyz", timeout=10).status_code == 200
    assert httpx.get(f"{server.base_url}/robots", timeout=10).status_code == 200
    time.sleep(0.2)
    log = server.log()
    assert "Application startup complete" in log and "plans run on" in log  # uvicorn's and the service's info
    assert "GET /robots" not in log and "GET /readyz" not in log  # the request lines are not


@pytest.mark.parametrize(("name", "value"), [("C2G_PORT", "70000"), ("C2G_CACHE_SIZE", "0"),
                                             ("C2G_MAX_CONCURRENT_PLANS", "-1")])
def test_invalid_settings_are_rejected_before_serving(name: str, value: str) -> None:
    result = subprocess.run(serve_command(), cwd=REPO_ROOT, env=child_env(**{name: value}),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode != 0
    assert "invalid settings" in result.stderr
    assert name.removeprefix("C2G_").lower() in result.stderr
