"""``/plan/stream`` with ``"stream": "trajectory"``: time-parameterised chunks a controller can start on, each
ending at rest, a later one replacing the previous one's points after its switch time with the same position and
velocity there (or joining at rest), within the (scaled) limits, each message below 1 MiB; the result says whether
they reach the goal and how the chunks joined."""

from __future__ import annotations

import asyncio
import json

import httpx
import numpy as np
import websockets

from .conftest import BLOCKED, BLOCKED_GOAL, BLOCKED_START, OPEN, OPEN_GOAL, OPEN_START, RunningServer

MIB = 1 << 20


async def _trajectory_stream(url: str, body: dict, timeout_s: float = 30.0) -> tuple[list[dict], list[int]]:
    """Every message of one trajectory request up to its result, and each message's size in bytes."""
    async with websockets.connect(f"{url}/plan/stream", max_size=None) as ws:
        await ws.send(json.dumps({"request_id": "t", "stream": "trajectory", **body}))
        messages, sizes = [], []
        while True:
            text = await asyncio.wait_for(ws.recv(), timeout_s)
            message = json.loads(text)
            messages.append(message)
            sizes.append(len(text.encode()))
            if message["type"] in ("result", "error", "cancelled"):
                return messages, sizes


def stream(server: RunningServer, body: dict) -> tuple[list[dict], list[int]]:
    return asyncio.run(_trajectory_stream(server.ws_url, body))


def points_of(messages: list[dict]) -> tuple[np.ndarray, ...]:
    """The points a controller executes: a message with ``replaces_from_s`` (its first part) drops the points at
    and after that time, after checking that its first point is the dropped point there (time, position,
    velocity)."""
    points: list[dict] = []
    for m in messages:
        if m["type"] != "trajectory":
            continue
        if m["replaces_from_s"] is not None and m["part"] == 0:
            assert m["join"] == "velocity" and m["fallback"] is None
            times = [p["time_from_start_s"] for p in points]
            keep = int(np.searchsorted(times, m["replaces_from_s"]))
            for key in ("time_from_start_s", "positions", "velocities"):
                assert points[keep][key] == m["points"][0][key], key
            assert any(v != 0 for v in m["points"][0]["velocities"])
            del points[keep:]
        points.extend(m["points"])
    return tuple(np.array([p[key] for p in points]) for key in
                 ("time_from_start_s", "positions", "velocities", "accelerations"))


def test_chunks_join_with_continuous_velocity_within_the_scaled_limits_and_end_at_the_goal(
        api_server: RunningServer):
    body = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START, "goal": OPEN_GOAL,
            "options": {"timeout_ms": 2000, "velocity_scaling": 0.5, "acceleration_scaling": 0.25}}
    messages, sizes = stream(api_server, body)
    *chunks, result = messages
    assert result["type"] == "result" and result["status"] == "success", result
    assert chunks and all(m["type"] == "trajectory" for m in chunks)
    assert [m["seq"] for m in chunks] == list(range(len(chunks)))
    assert all(m["joint_names"] == ["joint_1", "joint_2"] for m in chunks)
    assert result["joint_names"] == ["joint_1", "joint_2"] and result["times"] is None
    assert result["reached_goal"] is True and result["chunks"] == chunks[-1]["chunk"] + 1
    assert result["velocity_joins"] + result["rest_joins"] == result["chunks"] - 1
    assert result["velocity_joins"] == len({m["chunk"] for m in chunks if m["join"] == "velocity"})
    assert chunks[-1]["ends_at_goal"] and max(sizes) < MIB
    times, positions, velocities, accelerations = points_of(chunks)
    robot = httpx.get(f"{api_server.base_url}/robots/planar2").json()
    assert times[0] == 0.0 and np.all(np.diff(times) > 0)
    np.testing.assert_allclose(positions[0], OPEN_START)
    np.testing.assert_allclose(np.mod(positions[-1] - OPEN_GOAL + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-9)
    np.testing.assert_allclose(result["stopped_at"], positions[-1])
    assert abs(result["motion_duration_s"] - times[-1]) < 1e-9
    assert np.all(np.abs(velocities) <= 0.5 * np.array(robot["velocity_limits_rad_s"]) + 1e-9)
    assert np.all(np.abs(accelerations) <= 0.25 * np.array(robot["acceleration_limits_rad_s2"]) + 1e-9)
    # every chunk ends at rest (stop-safe); an at-rest join starts where and when the previous chunk ended
    for m in chunks:
        if m["part"] == m["parts"] - 1:
            np.testing.assert_array_equal(m["points"][-1]["velocities"], 0.0)
        if m["part"] == 0 and m["join"] == "at_rest":
            index = int(np.searchsorted(times, m["start_time_s"]))
            np.testing.assert_array_equal(velocities[index], 0.0)
    np.testing.assert_array_equal(velocities[[0, -1]], 0.0)
    # the points a controller executes are continuous in velocity: no finite-difference spike at the switches
    midpoint_speed = np.diff(positions, axis=0) / np.diff(times)[:, None]
    assert np.all(np.abs(midpoint_speed) <= 0.5 * np.array(robot["velocity_limits_rad_s"]) * 1.01 + 1e-9)
    # a controller interpolating between the points stays clear of the obstacles (FCL at every point)
    flags = httpx.post(f"{api_server.base_url}/check", json={"robot": "planar2", "workspace": OPEN,
                                                            "configurations": positions.tolist()}, timeout=30).json()
    assert not any(flags["in_collision"])


def test_a_plan_that_fails_says_where_the_motion_stops(api_server: RunningServer):
    body = {"robot": "planar2", "workspace": BLOCKED, "start": BLOCKED_START, "goal": BLOCKED_GOAL,
            "options": {"timeout_ms": 600}}
    messages, _ = stream(api_server, body)
    result = messages[-1]
    assert result["type"] == "result" and result["status"] in ("no_path", "timeout"), result
    assert result["reached_goal"] is False and result["waypoints"] == []
    chunks = [m for m in messages if m["type"] == "trajectory"]
    assert result["chunks"] == len({m["chunk"] for m in chunks})
    if chunks:  # the motion sent ends at rest at the last point sent
        last = chunks[-1]["points"][-1]
        np.testing.assert_allclose(result["stopped_at"], last["positions"])
        np.testing.assert_array_equal(last["velocities"], 0.0)
        assert not chunks[-1]["ends_at_goal"]
    else:
        np.testing.assert_allclose(result["stopped_at"], BLOCKED_START)


def test_a_long_gen3_chunk_is_split_below_one_mebibyte(api_server: RunningServer):
    scene = httpx.post(f"{api_server.base_url}/scenes/random", json={"robot": "gen3", "seed": 5}, timeout=60).json()
    body = {"robot": "gen3", "workspace": {"id": scene["workspace"]["id"]}, "start": scene["start"],
            "goal": scene["goal"], "options": {"timeout_ms": 3000, "sample_interval_s": 0.0005,
                                               "velocity_scaling": 0.5}}
    messages, sizes = stream(api_server, body)
    result = messages[-1]
    assert result["status"] == "success", result
    chunks = [m for m in messages if m["type"] == "trajectory"]
    assert max(m["parts"] for m in chunks) > 1 and max(sizes) < MIB
    times, *_ = points_of(chunks)
    assert np.all(np.diff(times) > 0) and np.diff(times).max() <= 0.0005 + 1e-9
    assert result["timing_ms"]["first_chunk"] <= result["timing_ms"]["total"]


def test_trajectory_options_outside_their_ranges_are_422_naming_the_field(http: httpx.Client,
                                                                          api_server: RunningServer):
    base = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START, "goal": OPEN_GOAL}
    for field, value in (("velocity_scaling", 0.0), ("velocity_scaling", 1.5), ("acceleration_scaling", -0.1),
                         ("sample_interval_s", 0.0)):
        response = http.post("/plan", json={**base, "options": {field: value}})
        assert response.status_code == 422 and f"options.{field}" in response.json()["detail"], response.text
    messages, _ = stream(api_server, {**base, "options": {"velocity_scaling": 2.0}})
    assert messages[-1]["type"] == "error" and messages[-1]["status_code"] == 422
    assert "options.velocity_scaling" in messages[-1]["detail"]
    messages, _ = stream(api_server, {**base, "stream": "positions"})
    assert messages[-1]["status_code"] == 422 and "stream" in messages[-1]["detail"]
    for joins in ("rest", None, True):
        messages, _ = stream(api_server, {**base, "options": {"joins": joins}})
        assert messages == [messages[-1]] and messages[-1]["type"] == "error", messages
        assert messages[-1]["status_code"] == 422 and "options.joins" in messages[-1]["detail"], messages


def test_joins_at_rest_is_a_request_option(api_server: RunningServer):
    """``"joins": "at_rest"``: every later chunk starts where and when the one before ended, at rest, none replaces
    a tail and none names a fallback (at rest was asked for)."""
    body = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START, "goal": OPEN_GOAL,
            "options": {"timeout_ms": 2000, "joins": "at_rest"}}
    messages, _ = stream(api_server, body)
    *chunks, result = messages
    assert result["type"] == "result" and result["status"] == "success" and result["reached_goal"], result
    assert result["velocity_joins"] == 0 and result["rest_joins"] == result["chunks"] - 1
    assert all(m["replaces_from_s"] is None and m["fallback"] is None for m in chunks)
    assert all(m["join"] == ("start" if m["chunk"] == 0 else "at_rest") for m in chunks)
    times, _, velocities, _ = points_of(chunks)
    assert np.all(np.diff(times) > 0) and np.all(velocities[[0, -1]] == 0.0)


def test_rest_plans_carry_joint_names_and_honour_the_options(http: httpx.Client):
    base = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START, "goal": OPEN_GOAL}
    full = http.post("/plan", json={**base, "options": {"time_parameterize": True}}).json()
    slow = http.post("/plan", json={**base, "options": {"time_parameterize": True, "velocity_scaling": 0.5,
                                                        "sample_interval_s": 0.02}}).json()
    assert full["joint_names"] == slow["joint_names"] == slow["times"]["joint_names"] == ["joint_1", "joint_2"]
    assert slow["times"]["duration_s"] > full["times"]["duration_s"] * 1.3
    assert np.diff(slow["times"]["times_s"]).max() <= 0.02 + 1e-9
