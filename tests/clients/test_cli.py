"""``c2g-client plan --demo`` and ``c2g-client bench`` against a real server, as console scripts."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from c2g_client.bench import percentile

KEY = "client-key"


def client_command() -> list[str]:
    script = Path(sys.executable).parent / "c2g-client"
    return [str(script)] if script.is_file() else [sys.executable, "-m", "c2g_client.cli"]


def run_client(server, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "C2G_URL": server.base_url, "C2G_API_KEY": KEY}
    return subprocess.run([*client_command(), *args], env=env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("robot", ["planar2", "gen3"])
def test_plan_demo_prints_a_summary(client_server, robot: str) -> None:
    result = run_client(client_server, "plan", "--robot", robot, "--demo", "--timeout-ms", "2000")
    assert result.returncode in (0, 1), result.stderr
    assert f"robot {robot}" in result.stdout
    assert "status " in result.stdout and "round trip" in result.stdout


def test_plan_demo_json_and_errors(client_server) -> None:
    result = run_client(client_server, "plan", "--robot", "planar2", "--demo", "--json")
    body = json.loads(result.stdout)
    assert body["result"]["status"] in ("success", "no_path", "timeout", "start_in_collision", "goal_in_collision")
    assert "total" in body["result"]["timing_ms"] and None not in body["result"]["timing_ms"].values()
    unknown = run_client(client_server, "plan", "--robot", "ur5", "--demo")
    assert unknown.returncode != 0
    assert "c2g-client: 404: unknown robot 'ur5'" in unknown.stderr


def test_url_and_key_may_come_before_or_after_the_subcommand(client_server) -> None:
    nowhere = {"C2G_URL": "http://127.0.0.1:9", "C2G_API_KEY": "wrong"}  # the flags must win over these
    env = {**os.environ, **nowhere}
    flags = ["--url", client_server.base_url, "--api-key", KEY]
    for argv in (["plan", *flags, "--robot", "planar2", "--demo"], [*flags, "plan", "--robot", "planar2", "--demo"],
                 ["--url", client_server.base_url, "plan", "--robot", "planar2", "--demo", "--api-key", KEY]):
        result = subprocess.run([*client_command(), *argv], env=env, capture_output=True, text=True, timeout=120)
        assert result.returncode in (0, 1) and "robot planar2" in result.stdout, (argv, result.stderr)
    wrong_key = subprocess.run([*client_command(), "plan", "--robot", "planar2", "--demo", *flags[:2]], env=env,
                               capture_output=True, text=True, timeout=120)
    assert wrong_key.returncode != 0 and "401" in wrong_key.stderr  # no flag after it: the env's key stays


def test_bench_reports_latency_throughput_and_memory(client_server, tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    result = run_client(client_server, "bench", "--robot", "planar2", "--clients", "1", "2", "--duration-s", "1.5",
                        "--queries", "5", "--json-out", str(out))
    assert result.returncode == 0, result.stderr
    assert "plans/s" in result.stdout and "server RSS" in result.stdout
    report = json.loads(out.read_text())
    assert [level["clients"] for level in report["levels"]] == [1, 2]
    for level in report["levels"]:
        assert level["requests"] > 0 and level["plans_per_s"] > 0
        assert 0 < level["p50_ms"] <= level["p95_ms"] <= level["p99_ms"]
    assert len(report["memory_mb"]) >= 2 and all(rss > 10 for _, rss in report["memory_mb"])
    assert report["inline_obstacles"] is False


def test_bench_can_send_the_obstacles_inline(client_server, tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    result = run_client(client_server, "bench", "--robot", "planar2", "--clients", "2", "--duration-s", "1",
                        "--queries", "3", "--inline", "--pause-s", "0.05", "--json-out", str(out))
    assert result.returncode == 0, result.stderr
    report = json.loads(out.read_text())
    assert report["inline_obstacles"] is True and "(sent inline)" in result.stdout
    assert report["pause_s"] == 0.05
    level = report["levels"][0]
    assert level["statuses"].get("success", 0) > 0  # warm queries that succeeded once (a loaded machine may time out)
    assert sum(level["statuses"].values()) == level["requests"]


def test_percentile_interpolates_between_order_statistics() -> None:
    assert percentile([3.0, 1.0, 2.0], 50) == 2.0
    assert percentile([1.0, 2.0], 50) == 1.5
    assert percentile([5.0], 99) == 5.0
    assert percentile(list(map(float, range(101))), 95) == 95.0
