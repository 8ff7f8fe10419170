"""Limits over real HTTP: 503 + Retry-After beyond C2G_MAX_CONCURRENT_PLANS, 413 bodies, the optional API key."""

from __future__ import annotations

import asyncio
import json
import threading
import time

import httpx
import pytest
import websockets

from .conftest import BLOCKED, BLOCKED_GOAL, BLOCKED_START, OPEN, OPEN_GOAL, OPEN_START, RunningServer

KEY = "s3cret-key"
AUTH = {"Authorization": f"Bearer {KEY}"}


@pytest.fixture(scope="module")
def guarded(launch_server) -> RunningServer:
    """One planning slot, Retry-After 2 s, and an API key."""
    return launch_server(C2G_API_KEY=KEY, C2G_MAX_CONCURRENT_PLANS="1", C2G_RETRY_AFTER_S="2")


def test_beyond_the_plan_slots_requests_get_503_with_retry_after(guarded: RunningServer) -> None:
    slow = {"robot": "planar2", "workspace": BLOCKED, "start": BLOCKED_START, "goal": BLOCKED_GOAL,
            "options": {"timeout_ms": 1500}}
    quick = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START, "goal": OPEN_GOAL}
    results = {}
    holder = threading.Thread(target=lambda: results.setdefault("slow", httpx.post(
        f"{guarded.base_url}/plan", json=slow, headers=AUTH, timeout=30)))
    holder.start()
    try:
        for _ in range(50):  # wait until the slow plan holds the slot
            if "c2g_plans_in_flight 1.0" in httpx.get(f"{guarded.base_url}/metrics", headers=AUTH).text:
                break
            threading.Event().wait(0.05)
        busy = httpx.post(f"{guarded.base_url}/plan", json=quick, headers=AUTH, timeout=30)
        assert busy.status_code == 503, busy.text
        assert busy.headers["retry-after"] == "2"
        assert "all 1 planning slots are busy" in busy.json()["detail"]
    finally:
        holder.join()
    assert results["slow"].json()["status"] == "no_path"
    assert httpx.post(f"{guarded.base_url}/plan", json=quick, headers=AUTH, timeout=30).json()["status"] == "success"
    metrics = httpx.get(f"{guarded.base_url}/metrics", headers=AUTH).text
    assert "c2g_plans_rejected_total 1.0" in metrics
    assert 'c2g_http_requests_total{method="POST",route="/plan",status="503"} 1.0' in metrics


def test_a_client_that_leaves_stops_its_plan_and_frees_the_slot(guarded: RunningServer) -> None:
    slow = {"robot": "planar2", "workspace": BLOCKED, "start": BLOCKED_START, "goal": BLOCKED_GOAL,
            "options": {"timeout_ms": 4000}}
    quick = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START, "goal": OPEN_GOAL}
    with pytest.raises(httpx.ReadTimeout):  # the client gives up after 0.5 s and closes its connection
        httpx.post(f"{guarded.base_url}/plan", json=slow, headers=AUTH, timeout=0.5)
    began = time.monotonic()
    while "c2g_plans_in_flight 0.0" not in httpx.get(f"{guarded.base_url}/metrics", headers=AUTH).text:
        assert time.monotonic() - began < 2.0, "the abandoned plan kept its slot"
        time.sleep(0.05)
    logged_499 = 'c2g_http_requests_total{method="POST",route="/plan",status="499"} 1.0'
    while logged_499 not in (metrics := httpx.get(f"{guarded.base_url}/metrics", headers=AUTH).text):
        assert time.monotonic() - began < 2.0, "the abandoned plan was not counted as 499 (client closed)"
        time.sleep(0.05)
    assert 'status="cancelled"' in metrics
    assert httpx.post(f"{guarded.base_url}/plan", json=quick, headers=AUTH, timeout=30).json()["status"] == "success"


@pytest.mark.parametrize("path", ["/robots", "/models", "/metrics", "/workspaces/abc", "/docs", "/openapi.json",
                                  "/robots/gen3/geometry", "/workspaces/abc/points"])
def test_the_api_key_guards_every_route_but_health(guarded: RunningServer, path: str) -> None:
    missing = httpx.get(f"{guarded.base_url}{path}")
    assert missing.status_code == 401
    assert missing.headers["www-authenticate"] == "Bearer"
    assert "expected the header 'Authorization: Bearer <key>'" in missing.json()["detail"]
    wrong = httpx.get(f"{guarded.base_url}{path}", headers={"Authorization": f"Bearer {KEY}x"})
    assert wrong.status_code == 401
    assert httpx.get(f"{guarded.base_url}{path}", headers=AUTH).status_code in (200, 404)


def test_health_routes_need_no_key(guarded: RunningServer) -> None:
    assert httpx.get(f"{guarded.base_url}/healthz").status_code == 200
    assert httpx.get(f"{guarded.base_url}/readyz").json()["status"] == "ready"
    for path in ("/healthz", "/readyz"):  # load balancers probe with HEAD too
        head = httpx.head(f"{guarded.base_url}{path}")
        assert head.status_code == 200 and head.content == b""


def test_the_viewer_page_and_its_files_need_no_key_but_its_data_does(guarded: RunningServer) -> None:
    page = httpx.get(f"{guarded.base_url}/viewer")
    assert page.status_code == 200 and "c2g viewer" in page.text
    assert httpx.get(f"{guarded.base_url}/viewer/static/viewer.js").status_code == 200
    assert httpx.get(f"{guarded.base_url}/viewer/static/../../robots").status_code == 401  # no escape by path
    scene = {"robot": "planar2", "seed": 1}
    assert httpx.post(f"{guarded.base_url}/scenes/random", json=scene).status_code == 401
    assert httpx.post(f"{guarded.base_url}/scenes/random", json=scene, headers=AUTH, timeout=30).status_code == 200
    fk = {"configurations": [[0.0, 0.0]]}
    assert httpx.post(f"{guarded.base_url}/robots/planar2/fk", json=fk).status_code == 401
    assert httpx.post(f"{guarded.base_url}/check", json={}).status_code == 401


def test_busy_websocket_requests_get_a_503_error_with_retry_after(guarded: RunningServer) -> None:
    async def scenario():
        async with websockets.connect(f"{guarded.ws_url}/plan/stream", additional_headers=AUTH) as ws:
            await ws.send(json.dumps({"request_id": "slow", "robot": "planar2", "workspace": BLOCKED,
                                      "start": BLOCKED_START, "goal": BLOCKED_GOAL, "options": {"timeout_ms": 800}}))
            await asyncio.sleep(0.3)
            await ws.send(json.dumps({"request_id": "quick", "robot": "planar2", "workspace": OPEN,
                                      "start": OPEN_START, "goal": OPEN_GOAL}))
            replies = {}
            while len(replies) < 2:
                message = json.loads(await ws.recv())
                if message["type"] in ("result", "error"):
                    replies[message["request_id"]] = message
            return replies

    replies = asyncio.run(scenario())
    assert replies["quick"]["type"] == "error" and replies["quick"]["status_code"] == 503
    assert replies["quick"]["retry_after_s"] == 2
    assert replies["slow"]["type"] == "result" and replies["slow"]["status"] == "no_path"


def test_the_websocket_needs_the_key(guarded: RunningServer) -> None:
    async def scenario():
        with pytest.raises(websockets.InvalidStatus) as refused:
            async with websockets.connect(f"{guarded.ws_url}/plan/stream"):
                pass
        async with websockets.connect(f"{guarded.ws_url}/plan/stream", additional_headers=AUTH) as ws:
            await ws.send(json.dumps({"request_id": "k", "robot": "planar2", "workspace": OPEN,
                                      "start": OPEN_START, "goal": OPEN_GOAL}))
            while (message := json.loads(await ws.recv()))["type"] == "waypoint":
                pass
        return refused.value.response.status_code, message

    status, message = asyncio.run(scenario())
    assert status == 403
    assert message["type"] == "result" and message["status"] == "success"


def test_a_browser_websocket_may_offer_the_key_as_a_subprotocol(guarded: RunningServer) -> None:
    """Browsers cannot set headers on a WebSocket (the viewer): ``c2g.bearer.<key>`` is accepted and echoed."""
    async def scenario():
        with pytest.raises(websockets.InvalidStatus) as refused:
            async with websockets.connect(f"{guarded.ws_url}/plan/stream", subprotocols=[f"c2g.bearer.{KEY}x"]):
                pass
        async with websockets.connect(f"{guarded.ws_url}/plan/stream", subprotocols=[f"c2g.bearer.{KEY}"]) as ws:
            chosen = ws.subprotocol
            await ws.send(json.dumps({"request_id": "b", "robot": "planar2", "workspace": OPEN,
                                      "start": OPEN_START, "goal": OPEN_GOAL}))
            while (message := json.loads(await ws.recv()))["type"] == "waypoint":
                pass
        return refused.value.response.status_code, chosen, message

    status, chosen, message = asyncio.run(scenario())
    assert status == 403
    assert chosen == f"c2g.bearer.{KEY}"
    assert message["type"] == "result" and message["status"] == "success"


@pytest.mark.parametrize("scheme", ["bearer", "BEARER", "Bearer", "bEaReR"])
def test_the_bearer_scheme_is_case_insensitive(guarded: RunningServer, scheme: str) -> None:
    """RFC 9110: the authentication scheme is case-insensitive; the key itself is not."""
    assert httpx.get(f"{guarded.base_url}/robots", headers={"Authorization": f"{scheme} {KEY}"}).status_code == 200
    assert httpx.get(f"{guarded.base_url}/robots",
                     headers={"Authorization": f"{scheme} {KEY.upper()}"}).status_code == 401


@pytest.mark.parametrize("order", ["wrong-then-right", "right-then-wrong", "right-twice"])
def test_several_authorization_headers_are_refused(guarded: RunningServer, order: str) -> None:
    """No last-one-wins (or first-one-wins): a request with more than one Authorization header is ambiguous."""
    right, wrong = f"Bearer {KEY}", f"Bearer {KEY}x"
    values = {"wrong-then-right": [wrong, right], "right-then-wrong": [right, wrong], "right-twice": [right, right]}
    response = httpx.get(f"{guarded.base_url}/robots", headers=[("Authorization", v) for v in values[order]])
    assert response.status_code == 401
    assert response.headers["www-authenticate"] == "Bearer"
    assert response.json()["detail"] == ("2 Authorization headers; expected exactly one header "
                                         "'Authorization: Bearer <key>'")


def test_a_websocket_selects_the_offered_key_that_matches_never_a_wrong_one(guarded: RunningServer) -> None:
    async def scenario():
        offered = [f"c2g.bearer.{KEY}x", f"c2g.bearer.{KEY}"]  # a wrong key first, then the right one
        async with websockets.connect(f"{guarded.ws_url}/plan/stream", subprotocols=offered) as ws:
            among_several = ws.subprotocol
            await ws.send(json.dumps({"request_id": "m", "robot": "planar2", "workspace": OPEN,
                                      "start": OPEN_START, "goal": OPEN_GOAL}))
            while (message := json.loads(await ws.recv()))["type"] == "waypoint":
                pass
        async with websockets.connect(f"{guarded.ws_url}/plan/stream", additional_headers=AUTH,
                                      subprotocols=[f"c2g.bearer.{KEY}x"]) as ws:
            with_header = ws.subprotocol  # authorised by the header: the wrong key offered is not echoed
        return among_several, message, with_header

    among_several, message, with_header = asyncio.run(scenario())
    assert among_several == f"c2g.bearer.{KEY}"
    assert message["type"] == "result" and message["status"] == "success"
    assert with_header is None


def test_a_websocket_with_several_authorization_headers_is_refused(guarded: RunningServer) -> None:
    async def scenario():
        headers = [("Authorization", f"Bearer {KEY}x"), ("Authorization", f"Bearer {KEY}")]
        with pytest.raises(websockets.InvalidStatus) as refused:
            async with websockets.connect(f"{guarded.ws_url}/plan/stream", additional_headers=headers):
                pass
        return refused.value.response.status_code

    assert asyncio.run(scenario()) == 403


def test_without_a_key_the_viewers_offered_subprotocol_is_still_selected(api_server: RunningServer) -> None:
    """A browser fails a handshake whose answer selects none of its offered subprotocols: with no key set, the
    key protocol the viewer offered (a key typed in needlessly) is selected."""
    async def scenario():
        async with websockets.connect(f"{api_server.ws_url}/plan/stream", subprotocols=["c2g.bearer.any"]) as ws:
            return ws.subprotocol

    assert asyncio.run(scenario()) == "c2g.bearer.any"


def _count(metrics: str, sample: str) -> float:
    """The value of one Prometheus sample line (0 when absent)."""
    for line in metrics.splitlines():
        if line.startswith(sample + " "):
            return float(line.rsplit(" ", 1)[1])
    return 0.0


def test_oversized_bodies_are_413_even_without_content_length(api_server: RunningServer) -> None:
    limit = 200_000  # API_LIMITS["C2G_MAX_BODY_BYTES"]
    plan_413 = 'c2g_http_requests_total{method="POST",route="/plan",status="413"}'
    workspaces_413 = 'c2g_http_requests_total{method="POST",route="/workspaces",status="413"}'
    before = httpx.get(f"{api_server.base_url}/metrics", timeout=30).text  # other tests share this server

    def chunks():
        yield b'{"robot": "planar2", "points": ['
        for _ in range(limit // 1000 + 1):
            yield b"[0.1, 0.2]," * 100
        yield b"[0.1, 0.2]]}"

    response = httpx.post(f"{api_server.base_url}/workspaces", content=chunks(),
                          headers={"content-type": "application/json"}, timeout=30)
    assert response.status_code == 413
    assert response.json() == {"detail": f"request body exceeds {limit} bytes (C2G_MAX_BODY_BYTES)"}
    declared = httpx.post(f"{api_server.base_url}/plan", content=b"x" * (limit + 1),
                          headers={"content-type": "application/json"}, timeout=30)
    assert declared.status_code == 413
    unknown = httpx.get(f"{api_server.base_url}/robots/ur5", timeout=30)  # a route's error, for the body format
    assert unknown.status_code == 404 and unknown.content.startswith(b'{"detail":"unknown robot')
    assert declared.content == f'{{"detail":"request body exceeds {limit} bytes (C2G_MAX_BODY_BYTES)"}}'.encode()
    metrics = httpx.get(f"{api_server.base_url}/metrics", timeout=30).text  # answered before routing, yet by route
    assert _count(metrics, plan_413) - _count(before, plan_413) == 1.0
    assert _count(metrics, workspaces_413) - _count(before, workspaces_413) == 1.0


def test_the_401_body_is_json_like_every_other_error(guarded: RunningServer) -> None:
    missing = httpx.get(f"{guarded.base_url}/robots")
    assert missing.content == (b'{"detail":"missing or wrong API key; expected the header '
                               b"'Authorization: Bearer <key>'\"}")
    assert int(missing.headers["content-length"]) == len(missing.content)


@pytest.fixture(scope="module")
def one_copy(launch_server) -> RunningServer:
    """One collision-checker copy per workspace: a second plan in the same workspace waits for the first."""
    return launch_server(C2G_SCENE_COPIES="1", C2G_MAX_CONCURRENT_PLANS="3")


def _hold_the_copy(server: RunningServer, results: dict) -> threading.Thread:
    slow = {"robot": "planar2", "workspace": BLOCKED, "start": BLOCKED_START, "goal": BLOCKED_GOAL,
            "options": {"timeout_ms": 2500}}
    holder = threading.Thread(target=lambda: results.setdefault("slow", httpx.post(
        f"{server.base_url}/plan", json=slow, timeout=30)))
    holder.start()
    began = time.monotonic()
    while "c2g_plans_in_flight 1.0" not in httpx.get(f"{server.base_url}/metrics").text:
        assert time.monotonic() - began < 10
        time.sleep(0.05)
    time.sleep(0.2)  # the slow plan has borrowed the copy
    return holder


def test_waiting_for_a_workspace_copy_counts_against_the_timeout(one_copy: RunningServer) -> None:
    results: dict = {}
    holder = _hold_the_copy(one_copy, results)
    try:
        began = time.monotonic()
        waited = httpx.post(f"{one_copy.base_url}/plan", json={
            "robot": "planar2", "workspace": BLOCKED, "start": [0.0, 0.0], "goal": [1.0, 0.0],
            "options": {"timeout_ms": 400}}, timeout=30).json()
        elapsed = time.monotonic() - began
    finally:
        holder.join()
    assert waited["status"] == "timeout" and waited["planner"] == "none" and waited["failed_stage"] == "copy_wait"
    assert "collision-checker copies of workspace" in waited["message"] and "C2G_SCENE_COPIES" in waited["message"]
    timing = waited["timing_ms"]
    # the deadline counts from the request's arrival: the wait lasts until it, whatever came before it took
    assert 395 <= timing["total"] <= 1000 and elapsed < 1.5  # not the holder's 2.5 s
    assert timing["copy_wait"] >= 0.5 * timing["total"]  # the wait, not reading the request, used the time
    assert results["slow"].json()["status"] == "no_path"


def test_a_client_that_leaves_while_waiting_for_a_copy_frees_its_slot(one_copy: RunningServer) -> None:
    results: dict = {}
    holder = _hold_the_copy(one_copy, results)
    try:
        quick = {"robot": "planar2", "workspace": BLOCKED, "start": [0.0, 0.0], "goal": [1.0, 0.0]}
        with pytest.raises(httpx.ReadTimeout):
            httpx.post(f"{one_copy.base_url}/plan", json=quick, timeout=0.4)
        began = time.monotonic()
        while "c2g_plans_in_flight 1.0" not in httpx.get(f"{one_copy.base_url}/metrics").text:
            assert time.monotonic() - began < 1.0, "the waiting plan kept its slot after its client left"
            time.sleep(0.05)
        assert results.get("slow") is None  # the holder is still planning: the waiter left on its own
    finally:
        holder.join()
    metrics = httpx.get(f"{one_copy.base_url}/metrics").text
    assert 'c2g_http_requests_total{method="POST",route="/plan",status="499"} 1.0' in metrics


@pytest.fixture(scope="module")
def one_lane(launch_server) -> RunningServer:
    """One plan thread (lane), two slots: a job waiting 10 ms for the lane starts on the extra thread."""
    return launch_server(C2G_PLAN_THREADS="1", C2G_MAX_CONCURRENT_PLANS="2", C2G_PLAN_SPILL_MS="10")


def test_a_long_plan_on_the_only_lane_does_not_hold_up_a_short_one(one_lane: RunningServer) -> None:
    slow = {"robot": "planar2", "workspace": BLOCKED, "start": BLOCKED_START, "goal": BLOCKED_GOAL,
            "options": {"timeout_ms": 2500}}
    quick = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START, "goal": OPEN_GOAL}
    results: dict = {}
    holder = threading.Thread(target=lambda: results.setdefault("slow", httpx.post(
        f"{one_lane.base_url}/plan", json=slow, timeout=30)))
    holder.start()
    try:
        began = time.monotonic()
        while "c2g_plans_in_flight 1.0" not in httpx.get(f"{one_lane.base_url}/metrics").text:
            assert time.monotonic() - began < 10
            time.sleep(0.05)
        time.sleep(0.1)  # the slow plan is running on the lane
        asked = time.monotonic()
        answer = httpx.post(f"{one_lane.base_url}/plan", json=quick, timeout=30)
        waited = time.monotonic() - asked
        assert answer.status_code == 200 and answer.json()["status"] == "success"
        assert results.get("slow") is None and waited < 1.5  # answered while the slow plan still ran
    finally:
        holder.join()
    assert results["slow"].json()["status"] == "no_path"
    assert "c2g_plan_jobs_spilled_total 1.0" in httpx.get(f"{one_lane.base_url}/metrics").text
