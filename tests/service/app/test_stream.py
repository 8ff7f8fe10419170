"""``/plan/stream`` over a real WebSocket: validated waypoints then a result, several requests per connection,
errors that leave it open, cancel and disconnect."""

from __future__ import annotations

import asyncio
import json
import sys
import time

import httpx
import numpy as np
import pytest
import websockets
from hypothesis import given, settings
from hypothesis import strategies as st

from service.app.content_type import json_nesting_depth

from .conftest import BLOCKED, BLOCKED_GOAL, BLOCKED_START, OPEN, OPEN_GOAL, OPEN_START, RunningServer


def plan_message(request_id: str, workspace: dict = OPEN, start=OPEN_START, goal=OPEN_GOAL, timeout_ms=2000,
                 **options) -> str:
    return json.dumps({"request_id": request_id, "robot": "planar2", "workspace": workspace, "start": start,
                       "goal": goal, "options": {"timeout_ms": timeout_ms, **options}})


async def receive_until(ws, request_id: str, final=("result", "error", "cancelled"), timeout_s=20.0) -> list[dict]:
    """Messages for request_id up to and including its final one (others are dropped)."""
    messages = []
    while True:
        message = json.loads(await asyncio.wait_for(ws.recv(), timeout_s))
        if message.get("request_id") == request_id:
            messages.append(message)
            if message["type"] in final:
                return messages


async def receive_all(ws, request_ids: set[str], timeout_s=20.0) -> dict[str, list[dict]]:
    """Messages by request_id until every one of ``request_ids`` got its final message (one reader)."""
    messages: dict[str, list[dict]] = {request_id: [] for request_id in request_ids}
    open_ids = set(request_ids)
    while open_ids:
        message = json.loads(await asyncio.wait_for(ws.recv(), timeout_s))
        if message.get("request_id") in messages:
            messages[message["request_id"]].append(message)
            if message["type"] in ("result", "error", "cancelled"):
                open_ids.discard(message["request_id"])
    return messages


def run(coroutine):
    return asyncio.run(coroutine)


def metric(base_url: str, name: str) -> float:
    for line in httpx.get(f"{base_url}/metrics", timeout=10).text.splitlines():
        if line.startswith(name + " ") or line.startswith(name + "{"):
            return float(line.rsplit(" ", 1)[1])
    raise AssertionError(f"{name} not in /metrics")


def cancelled_plans(base_url: str) -> float:
    """Plans the planner ended with status "cancelled" (c2g_plans_total, summed over robots and planners)."""
    lines = httpx.get(f"{base_url}/metrics", timeout=10).text.splitlines()
    return sum(float(line.rsplit(" ", 1)[1]) for line in lines
               if line.startswith("c2g_plans_total{") and 'status="cancelled"' in line)


def test_waypoints_stream_in_order_then_the_result(api_server: RunningServer) -> None:
    async def scenario():
        async with websockets.connect(f"{api_server.ws_url}/plan/stream") as ws:
            await ws.send(plan_message("a"))
            return await receive_until(ws, "a")

    messages = run(scenario())
    *waypoints, result = messages
    assert result["type"] == "result" and result["status"] == "success", result
    assert "waypoints" not in result and result["planner"] in ("c2g", "c2g+rrtconnect")
    assert [m["type"] for m in waypoints] == ["waypoint"] * len(waypoints) and len(waypoints) >= 2
    assert [m["seq"] for m in waypoints] == list(range(len(waypoints)))
    np.testing.assert_allclose(waypoints[0]["q"], OPEN_START)
    np.testing.assert_allclose(waypoints[-1]["q"], OPEN_GOAL)
    rest = httpx.post(f"{api_server.base_url}/plan", json=json.loads(plan_message("a")) | {"request_id": None},
                      timeout=30)
    assert rest.status_code == 422  # request_id belongs to the stream only
    body = json.loads(plan_message("a"))
    del body["request_id"]
    rest = httpx.post(f"{api_server.base_url}/plan", json=body, timeout=30).json()
    assert rest["waypoints"] == [m["q"] for m in waypoints]  # the same (deterministic) plan


def test_several_requests_share_a_connection_and_errors_leave_it_usable(api_server: RunningServer) -> None:
    async def scenario():
        async with websockets.connect(f"{api_server.ws_url}/plan/stream") as ws:
            await ws.send("not json")
            not_json = json.loads(await ws.recv())
            await ws.send(json.dumps({"request_id": "bad", "robot": "planar2", "workspace": OPEN,
                                      "start": [0.0], "goal": OPEN_GOAL}))
            bad = await receive_until(ws, "bad")
            await ws.send(json.dumps({"type": "dance", "request_id": "odd"}))
            odd = await receive_until(ws, "odd")
            await ws.send(json.dumps({"type": "cancel", "request_id": "ghost"}))
            ghost = await receive_until(ws, "ghost")
            await ws.send(plan_message("one"))
            await ws.send(plan_message("two", goal=[-2.0, 0.5]))
            both = await receive_all(ws, {"one", "two"})
            return not_json, bad, odd, ghost, both["one"], both["two"]

    not_json, bad, odd, ghost, one, two = run(scenario())
    assert not_json["type"] == "error" and not_json["status_code"] == 422 and "not JSON" in not_json["detail"]
    assert bad == [{"type": "error", "request_id": "bad", "status_code": 422,
                    "detail": bad[0]["detail"]}] and "start must be a list of 2 joint values" in bad[0]["detail"]
    assert odd[0]["status_code"] == 422 and "expected one of: plan, cancel" in odd[0]["detail"]
    assert ghost[0]["status_code"] == 404 and "unknown request_id 'ghost'" in ghost[0]["detail"]
    assert one[-1]["type"] == two[-1]["type"] == "result"
    assert one[-1]["status"] == "success" and two[-1]["status"] == "success"
    np.testing.assert_allclose(two[-2]["q"], [-2.0, 0.5])


def test_cancel_stops_the_plan_inside_the_planner_and_frees_its_slot(api_server: RunningServer) -> None:
    async def scenario():
        async with websockets.connect(f"{api_server.ws_url}/plan/stream") as ws:
            await ws.send(plan_message("slow", BLOCKED, BLOCKED_START, BLOCKED_GOAL, timeout_ms=5000))
            await asyncio.sleep(0.3)
            busy = metric(api_server.base_url, "c2g_plans_in_flight")
            began = time.perf_counter()
            await ws.send(json.dumps({"type": "cancel", "request_id": "slow"}))
            messages = await receive_until(ws, "slow")
            waited = time.perf_counter() - began
            free = metric(api_server.base_url, "c2g_plans_in_flight")  # the ack comes once the planner returned
            await ws.send(plan_message("after"))  # the connection still plans
            after = await receive_until(ws, "after")
            return busy, messages, waited, free, after

    busy, messages, waited, free, after = run(scenario())
    assert busy >= 1
    assert messages == [{"type": "cancelled", "request_id": "slow", "waypoints_sent": 0}]
    assert waited < 1.0  # the plan's deadline was 5 s away
    assert free == 0
    assert after[-1]["type"] == "result" and after[-1]["status"] == "success"
    assert cancelled_plans(api_server.base_url) >= 1  # the planner itself returned "cancelled"


def test_waypoints_stream_while_the_plan_runs(api_server: RunningServer) -> None:
    """smooth=false: the descent's FCL-validated prefix streams before the plan ends (here it never would: the
    goal is walled off and RRT-Connect searches to the 5 s deadline), and the cancel counts what was sent."""
    async def scenario():
        async with websockets.connect(f"{api_server.ws_url}/plan/stream") as ws:
            began = time.perf_counter()
            await ws.send(plan_message("grow", BLOCKED, BLOCKED_START, BLOCKED_GOAL, timeout_ms=5000, smooth=False))
            early = [json.loads(await asyncio.wait_for(ws.recv(), 5)) for _ in range(2)]
            first_two_s = time.perf_counter() - began
            await ws.send(json.dumps({"type": "cancel", "request_id": "grow"}))
            rest = await receive_until(ws, "grow")
            return early, first_two_s, rest

    early, first_two_s, rest = run(scenario())
    assert [m["type"] for m in early] == ["waypoint", "waypoint"] and first_two_s < 2.0
    *more, final = rest
    waypoints = early + more
    assert [m["type"] for m in waypoints] == ["waypoint"] * len(waypoints)
    assert [m["seq"] for m in waypoints] == list(range(len(waypoints)))
    np.testing.assert_allclose(waypoints[0]["q"], BLOCKED_START)
    assert final == {"type": "cancelled", "request_id": "grow", "waypoints_sent": len(waypoints)}


def test_an_unsmoothed_stream_is_the_post_plan_path(api_server: RunningServer) -> None:
    async def scenario():
        async with websockets.connect(f"{api_server.ws_url}/plan/stream") as ws:
            await ws.send(plan_message("plain", smooth=False))
            return await receive_until(ws, "plain")

    *waypoints, result = run(scenario())
    assert result["type"] == "result" and result["status"] == "success", result
    body = json.loads(plan_message("plain", smooth=False))
    del body["request_id"]
    rest = httpx.post(f"{api_server.base_url}/plan", json=body, timeout=30).json()
    assert [m["q"] for m in waypoints] == rest["waypoints"] and len(waypoints) >= 2


def test_duplicate_running_request_id_is_refused(api_server: RunningServer) -> None:
    async def scenario():
        async with websockets.connect(f"{api_server.ws_url}/plan/stream") as ws:
            await ws.send(plan_message("same", BLOCKED, BLOCKED_START, BLOCKED_GOAL, timeout_ms=500))
            await ws.send(plan_message("same"))
            return await receive_until(ws, "same", final=("error",)), await receive_until(ws, "same")

    duplicate, first = run(scenario())
    assert len(duplicate) == 1
    assert duplicate[0]["status_code"] == 409
    assert first[-1]["type"] == "result" and first[-1]["status"] == "no_path"




def test_disconnect_cancels_the_connections_plans(api_server: RunningServer) -> None:
    async def scenario():
        ws = await websockets.connect(f"{api_server.ws_url}/plan/stream")
        for k in range(3):
            await ws.send(plan_message(f"gone-{k}", BLOCKED, BLOCKED_START, BLOCKED_GOAL, timeout_ms=5000))
        await asyncio.sleep(0.3)
        busy = metric(api_server.base_url, "c2g_plans_in_flight")
        await ws.close()
        return busy

    before = cancelled_plans(api_server.base_url)
    busy = run(scenario())
    closed = time.monotonic()
    assert busy >= 1
    deadline = closed + 1.5  # the plans' deadlines are 5 s away: the stop signal ends them within milliseconds
    while time.monotonic() < deadline:
        if metric(api_server.base_url, "c2g_plans_in_flight") == 0 and \
                metric(api_server.base_url, "c2g_websocket_connections") == 0:
            break
        time.sleep(0.1)
    assert metric(api_server.base_url, "c2g_plans_in_flight") == 0
    assert metric(api_server.base_url, "c2g_websocket_connections") == 0
    assert cancelled_plans(api_server.base_url) - before == busy  # each plan that had started was stopped
    assert "Traceback" not in api_server.log()


@pytest.mark.parametrize(("payload", "status"), [(json.dumps([1, 2]), 422), (json.dumps({"type": "cancel"}), 404),
                                               ("x" * 300_000, 413)])
def test_odd_messages_get_errors_and_the_connection_stays_usable(api_server: RunningServer, payload: str,
                                                                 status: int) -> None:
    async def scenario():
        async with websockets.connect(f"{api_server.ws_url}/plan/stream", max_size=None) as ws:
            await ws.send(payload)
            error = json.loads(await asyncio.wait_for(ws.recv(), 10))
            await ws.send(plan_message("next"))
            return error, await receive_until(ws, "next")

    error, after = run(scenario())
    assert error["type"] == "error" and error["status_code"] == status
    assert after[-1]["type"] == "result" and after[-1]["status"] == "success"


def test_messages_far_beyond_the_limit_close_the_connection(api_server: RunningServer) -> None:
    async def scenario():
        async with websockets.connect(f"{api_server.ws_url}/plan/stream", max_size=None) as ws:
            await ws.send("x" * 1_000_000)  # over 4 x C2G_MAX_BODY_BYTES: uvicorn refuses the frame
            await asyncio.wait_for(ws.recv(), 10)

    with pytest.raises(websockets.ConnectionClosed) as closed:
        run(scenario())
    assert closed.value.rcvd is not None and closed.value.rcvd.code == 1009


@pytest.mark.parametrize(("payload", "detail"), [
    ("[" * 50_000 + "]" * 50_000, "message nests arrays/objects 50000 deep; expected at most 32"),  # RecursionError
    ('{"request_id": "deep", "robot": "planar2", "x": ' + "[" * 33 + "]" * 33 + "}",  # just over the limit
     "message nests arrays/objects 34 deep; expected at most 32"),
    ('{"start": [1' + "0" * 5000 + "]}", "message is not JSON (Exceeds the limit (4300 digits)"),  # a ValueError
    (b"\xff\xfe{}", "binary message is not valid UTF-8 (byte 0xff at offset 0); expected UTF-8 JSON"),
    (b'{"request_id": "\xc3"}', "binary message is not valid UTF-8 (byte 0xc3 at offset 16)"),
], ids=["50000-deep", "34-deep", "5000-digit-int", "binary-utf16", "binary-truncated-utf8"])
def test_unparsable_messages_are_422_and_the_connection_stays_usable(api_server: RunningServer,
                                                                     payload: str | bytes, detail: str) -> None:
    """Each of these once raised out of the handler ('Exception in ASGI application', no close frame) or, for
    binary frames, was parsed with replacement characters."""
    async def scenario():
        async with websockets.connect(f"{api_server.ws_url}/plan/stream", max_size=None) as ws:
            await ws.send(payload)
            error = json.loads(await asyncio.wait_for(ws.recv(), 10))
            await ws.send(plan_message("next").encode())  # a binary frame of UTF-8 JSON plans like text
            return error, await receive_until(ws, "next")

    error, after = run(scenario())
    assert error["type"] == "error" and error["status_code"] == 422 and error["request_id"] is None, error
    assert error["detail"].startswith(detail), error["detail"]
    assert after[-1]["type"] == "result" and after[-1]["status"] == "success"
    assert "Exception in ASGI application" not in api_server.log()


FAULTY_SERVER = """
import service.app.routers.stream as stream

handle = stream.StreamSession.handle

async def faulty_handle(self, text):
    if text == "boom":
        raise RuntimeError("injected fault")
    return await handle(self, text)

stream.StreamSession.handle = faulty_handle
from service.app.cli import main
main([])
"""


def test_a_bug_in_the_handler_closes_with_1011_and_logs_the_traceback(launch_server) -> None:
    """A fault injected into StreamSession.handle (a real server, patched before it starts)."""
    server = launch_server([sys.executable, "-c", FAULTY_SERVER])

    async def scenario():
        async with websockets.connect(f"{server.ws_url}/plan/stream") as ws:
            await ws.send(plan_message("fine"))
            fine = await receive_until(ws, "fine")
            await ws.send("boom")
            with pytest.raises(websockets.ConnectionClosed) as closed:
                await asyncio.wait_for(ws.recv(), 10)
        return fine, closed.value

    fine, closed = run(scenario())
    assert fine[-1]["type"] == "result" and fine[-1]["status"] == "success"  # the server works until the fault
    assert closed.rcvd is not None and closed.rcvd.code == 1011  # a close frame, not a dropped socket (1006)
    assert closed.rcvd.reason == "internal server error"
    deadline = time.monotonic() + 5
    while "injected fault" not in server.log() and time.monotonic() < deadline:
        time.sleep(0.1)
    log = server.log()
    assert "unhandled error on /plan/stream" in log and "Traceback" in log and "RuntimeError: injected fault" in log
    assert "Exception in ASGI application" not in log
    assert metric(server.base_url, "c2g_websocket_connections") == 0
    assert httpx.get(f"{server.base_url}/healthz", timeout=10).status_code == 200


def json_depth(value) -> int:
    if isinstance(value, dict):
        return 1 + max(map(json_depth, value.values()), default=0)
    if isinstance(value, list):
        return 1 + max(map(json_depth, value), default=0)
    return 0


json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.text(alphabet='[]{}"\\ab\n\u00e9'),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(alphabet='[]{}"\\a'), children,
                                                                      max_size=4),
    max_leaves=30)


@settings(max_examples=300, deadline=None)
@given(value=json_values, ascii_only=st.booleans())
def test_the_depth_pre_scan_agrees_with_the_parser(value, ascii_only: bool) -> None:
    """json_nesting_depth (the scan before json.loads) is the real nesting depth, whatever brackets, quotes and
    backslashes the strings hold."""
    assert json_nesting_depth(json.dumps(value, ensure_ascii=ascii_only)) == json_depth(value)
