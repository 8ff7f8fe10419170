"""Inputs that cost memory or time are bounded, deadlines hold, and no request can crash the server (real uvicorn)."""

from __future__ import annotations

import json
import math
import socket
import time
from concurrent.futures import ThreadPoolExecutor
from urllib.parse import urlparse

import httpx
import pytest
from websockets.sync.client import connect

from service.app.requests import MAX_CHECK_CONFIGURATIONS, MAX_DEPTH_PIXELS, MAX_GOALS
from tests.service.app.conftest import (
    BLOCKED,
    BLOCKED_GOAL,
    BLOCKED_START,
    OPEN,
    OPEN_GOAL,
    OPEN_START,
    RunningServer,
)

FAR_POINTS = [[1e200, 0.0, 0.0], [0.5, 0.0, 0.0]]  # killed the process (segfault in FCL's tree set-up)
GEN3_START = [0.0] * 7


def assert_alive(server: RunningServer) -> None:
    assert server.process.poll() is None, f"the server died:\n{server.log()[-3000:]}"
    assert httpx.get(f"{server.base_url}/healthz", timeout=5).status_code == 200


@pytest.mark.parametrize(("path", "body"), [
    ("/workspaces", {"robot": "gen3", "points": FAR_POINTS}),
    ("/plan", {"robot": "gen3", "workspace": {"points": FAR_POINTS}, "start": GEN3_START, "goal": GEN3_START}),
    ("/cost", {"robot": "gen3", "workspace": {"points": FAR_POINTS}, "starts": [GEN3_START], "goals": [GEN3_START]}),
    ("/check", {"robot": "gen3", "workspace": {"points": FAR_POINTS}, "configurations": [GEN3_START]}),
    ("/workspaces", {"robot": "gen3", "spheres": [{"center": [0.0, 0.0, 0.0], "radius": 1e308}]}),
    ("/workspaces", {"robot": "gen3", "boxes": [{"center": [0.0, 0.0, 0.0], "size": [1e308, 1.0, 1.0]}]}),
    ("/workspaces", {"robot": "gen3", "boxes": [{"center": [999.9, 0.0, 0.0], "size": [1.0, 1.0, 1.0]}]}),
    ("/workspaces", {"robot": "planar2", "spheres": [{"center": [1e300, 0.0], "radius": 0.1}]}),
])
def test_far_or_huge_obstacles_are_422_and_the_server_lives(api_server: RunningServer, http: httpx.Client,
                                                           path: str, body: dict) -> None:
    response = http.post(path, json=body)
    assert response.status_code == 422, response.text
    detail = response.json()["detail"]
    assert "1000" in detail or "2000" in detail, detail  # the documented range: ±1000 m, sizes up to 2000 m
    assert "9223372036854775806" not in detail
    assert_alive(api_server)


def test_far_points_over_the_websocket_are_an_error_message(api_server: RunningServer) -> None:
    with connect(f"{api_server.ws_url}/plan/stream", open_timeout=10) as ws:
        ws.send(json.dumps({"request_id": "far", "robot": "gen3", "workspace": {"points": FAR_POINTS},
                            "start": GEN3_START, "goal": GEN3_START}))
        reply = json.loads(ws.recv(timeout=30))
    assert reply["type"] == "error" and reply["status_code"] == 422 and "1000" in reply["detail"], reply
    assert_alive(api_server)


def test_goal_sets_are_bounded(http: httpx.Client) -> None:
    body = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START, "goals": [[0.5, 0.5]] * (MAX_GOALS + 1)}
    response = http.post("/plan", json=body)
    assert response.status_code == 422 and f"at most {MAX_GOALS} items" in response.json()["detail"]


def test_check_honours_its_deadline_and_says_how_far_it_got(http: httpx.Client) -> None:
    configurations = [[round(0.0003 * k, 4), 0.5] for k in range(MAX_CHECK_CONFIGURATIONS)]
    whole = http.post("/check", json={"robot": "planar2", "workspace": OPEN, "configurations": configurations[:50]})
    assert whole.status_code == 200 and whole.json()["complete"] and whole.json()["checked"] == 50
    cut = http.post("/check", json={"robot": "planar2", "workspace": OPEN, "configurations": configurations,
                                    "timeout_ms": 1})
    assert cut.status_code == 200, cut.text
    answer = cut.json()
    assert not answer["complete"] and answer["checked"] < len(configurations)
    assert len(answer["in_collision"]) == answer["checked"]
    too_many = http.post("/check", json={"robot": "planar2", "workspace": OPEN,
                                         "configurations": [[0.0, 0.0]] * (MAX_CHECK_CONFIGURATIONS + 1)})
    assert too_many.status_code in (413, 422)  # the small test server's body limit may answer first


def test_depth_images_are_bounded_in_pixels(http: httpx.Client) -> None:
    width = 4096
    height = MAX_DEPTH_PIXELS // width + 1
    body = {"robot": "gen3", "depth_image": {"width": width, "height": height, "depth_m": [1.0], "fx": 500.0,
                                             "fy": 500.0, "cx": 0.0, "cy": 0.0,
                                             "camera_pose": [[float(i == j) for j in range(4)] for i in range(4)]}}
    response = http.post("/workspaces", json=body)
    assert response.status_code == 422
    assert f"expected at most {MAX_DEPTH_PIXELS}" in response.json()["detail"]


def _hold_every_slot(server: RunningServer, slots: int):
    """``slots`` plans that search until their 3 s deadline (BLOCKED has no path), running in the background."""
    body = {"robot": "planar2", "workspace": BLOCKED, "start": BLOCKED_START, "goal": BLOCKED_GOAL,
            "options": {"timeout_ms": 3000}}
    pool = ThreadPoolExecutor(slots)
    futures = [pool.submit(httpx.post, f"{server.base_url}/plan", json=body, timeout=30) for _ in range(slots)]
    return pool, futures


def test_a_body_is_not_read_before_a_slot_is_free(launch_server) -> None:
    """With every slot busy, a request is refused (503) before its body is read: a body still arriving gets its
    answer at once, so parsing large bodies is bounded by C2G_MAX_CONCURRENT_PLANS like planning."""
    server = launch_server(C2G_MAX_CONCURRENT_PLANS="2")
    pool, futures = _hold_every_slot(server, 2)
    try:
        time.sleep(1.0)  # both plans are running
        address = urlparse(server.base_url)
        with socket.create_connection((address.hostname, address.port), timeout=10) as sock:
            sock.sendall(b"POST /workspaces HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                         b"Content-Length: 100000\r\n\r\n{\"robot\": \"planar2\", \"points\": [")  # no more comes
            answer = sock.recv(4096).decode(errors="replace")
        assert answer.startswith("HTTP/1.1 503"), answer
        assert "retry-after: 1" in answer.lower()
    finally:
        statuses = [future.result().status_code for future in futures]
        pool.shutdown()
    assert statuses == [200, 200]
    assert_alive(server)


def test_large_websocket_messages_take_a_slot_before_they_are_parsed(launch_server) -> None:
    """A message beyond 64 KiB is parsed in a plan slot: with every slot busy it gets 503 at once (a cancel still
    works without a slot); with a free slot it plans as usual."""
    server = launch_server(C2G_MAX_CONCURRENT_PLANS="1")
    ring = [[round(0.7 + 0.1 * math.cos(k / 800), 6), round(0.7 + 0.1 * math.sin(k / 800), 6)] for k in range(5000)]
    large = {"request_id": "large", "robot": "planar2", "workspace": {"points": ring}, "start": OPEN_START,
             "goal": OPEN_GOAL, "options": {"timeout_ms": 2000}}
    assert len(json.dumps(large)) > 64 * 1024
    blocked = {"request_id": "blocked", "robot": "planar2", "workspace": BLOCKED, "start": BLOCKED_START,
               "goal": BLOCKED_GOAL, "options": {"timeout_ms": 3000}}
    with connect(f"{server.ws_url}/plan/stream", open_timeout=10, max_size=None) as ws:
        ws.send(json.dumps(blocked))
        time.sleep(0.5)  # the blocked plan holds the only slot
        ws.send(json.dumps({**large, "bogus": 1}))  # not even parsed: no slot is free
        busy = json.loads(ws.recv(timeout=2))
        assert busy["type"] == "error" and busy["status_code"] == 503 and busy["retry_after_s"] == 1, busy
        ws.send(json.dumps({"type": "cancel", "request_id": "blocked"}))
        assert json.loads(ws.recv(timeout=5))["type"] == "cancelled"
        ws.send(json.dumps(large))
        kinds = []
        while not kinds or kinds[-1] not in ("result", "error"):
            kinds.append(json.loads(ws.recv(timeout=30))["type"])
    assert kinds[-1] == "result" and "waypoint" in kinds, kinds
    assert_alive(server)


def test_primitives_are_bounded_in_number(http: httpx.Client) -> None:
    from service.app.requests import MAX_PRIMITIVES

    spheres = [{"center": [0.5 + 1e-3 * k, 0.5, 0.3], "radius": 0.01} for k in range(MAX_PRIMITIVES)]
    too_many = http.post("/workspaces", json={"robot": "gen3", "spheres": spheres,
                                              "boxes": [{"center": [0.0, 0.6, 0.3], "size": [0.1, 0.1, 0.1]}]})
    assert too_many.status_code == 422, too_many.text
    assert f"expected at most {MAX_PRIMITIVES} together" in too_many.json()["detail"]
