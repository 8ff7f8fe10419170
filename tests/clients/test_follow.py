"""``c2g-client follow``: a controller that follows the trajectory stream of a real server at a fixed rate."""

from __future__ import annotations

import asyncio
import json

import pytest
from c2g_client import C2GClient
from c2g_client.follow import TrajectoryBuffer, follow, trajectory_request

from .test_cli import KEY, run_client


def test_follow_reaches_the_goal_with_small_steady_commands(client_server) -> None:
    # real time: the server places switch times by the wall clock, so that every switch comes in time
    result = run_client(client_server, "follow", "--robot", "planar2", "--seed", "7", "--rate-hz", "200",
                        "--timeout-ms", "2000", "--json")
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(result.stdout)
    with C2GClient(client_server.base_url, KEY) as client:
        scene = client.random_scene("planar2", 7)
    assert report["status"] == "success" and report["reached_goal"] and report["chunks"] >= 1
    assert report["joint_names"] == ["joint_1", "joint_2"]
    assert report["first_chunk_ms"] <= report["result_ms"]
    assert report["final_command"] == pytest.approx(report["stopped_at"], abs=1e-9)
    gap = [(a - b + 3.141592653589793) % 6.283185307179586 - 3.141592653589793
           for a, b in zip(report["final_command"], scene.goal, strict=True)]
    assert max(abs(g) for g in gap) < 1e-6
    # 2 rad/s at most, 200 commands a second: at most 0.01 rad between commands, switches included
    assert 0 < report["max_command_step_rad"] <= 2.0 / 200 * 1.01  # (cubic interpolation: within 1 %)
    assert report["commands"] >= report["motion_duration_s"] * 200 * 0.9
    assert all(waited >= 0 for _, waited in report["waits"])
    assert report["velocity_joins"] + report["rest_joins"] == report["chunks"] - 1
    assert len(report["switches"]) == report["velocity_joins"] and len(report["fallbacks"]) <= report["rest_joins"]
    # a switch that came in time starts exactly at the old trajectory's state there: no velocity jump
    assert all(jump <= 1e-9 for _, late, jump in report["switches"] if late == 0)
    # the rest replaced the first chunk's tail while moving; a switch that came a little late for this controller
    # (its clock starts when the first message arrives, the server's when it sends it) jumps very little
    assert report["velocity_joins"] >= 1 and report["max_switch_jump_rad_s"] <= 0.05, report["switches"]



def test_follow_with_joins_at_rest_never_switches(client_server) -> None:
    """``--joins at_rest`` reaches the server as ``options.joins``: no chunk replaces a tail, none names a fallback."""
    result = run_client(client_server, "follow", "--robot", "planar2", "--seed", "7", "--rate-hz", "100",
                        "--speedup", "4", "--timeout-ms", "2000", "--joins", "at_rest", "--json")
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(result.stdout)
    assert report["status"] == "success" and report["reached_goal"], report
    assert report["velocity_joins"] == 0 and report["rest_joins"] == report["chunks"] - 1
    assert report["switches"] == [] and report["fallbacks"] == []
    body = trajectory_request("planar2", {"id": "ws"}, [0.0, 0.0], [1.0, 1.0], joins="at_rest", timeout_ms=None)
    assert body["options"] == {"joins": "at_rest"}

def test_follow_prints_where_it_waited(client_server) -> None:
    result = run_client(client_server, "follow", "--robot", "planar2", "--seed", "7", "--speedup", "8", "--pose")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "reached goal True" in result.stdout and "waited" in result.stdout and "first chunk after" in result.stdout


def test_a_failed_plan_leaves_the_follower_where_the_stream_stopped(client_server) -> None:
    blocked = {"spheres": [{"center": [0.0, 0.3], "radius": 0.06}, {"center": [0.0, -0.3], "radius": 0.06}]}
    body = trajectory_request("planar2", blocked, [0.0, 0.0], [3.1, 0.0], timeout_ms=500)
    with C2GClient(client_server.base_url, KEY) as client:
        report = asyncio.run(follow(client.ws_url, body, rate_hz=100, speedup=10, headers=client.headers))
    assert report.status in ("no_path", "timeout") and not report.reached_goal
    if report.chunks:
        assert report.final_command == pytest.approx(report.stopped_at, abs=1e-9)
    else:
        assert report.stopped_at == [0.0, 0.0] and report.commands == 0


def test_the_buffer_interpolates_through_its_points() -> None:
    buffer = TrajectoryBuffer()
    buffer.extend([{"time_from_start_s": 0.0, "positions": [0.0], "velocities": [0.0]},
                   {"time_from_start_s": 1.0, "positions": [1.0], "velocities": [0.0]}])
    assert buffer.sample(-1.0) == [0.0] and buffer.sample(2.0) == [1.0]
    assert buffer.sample(0.5) == pytest.approx([0.5]) and buffer.sample(0.25)[0] < 0.25  # eased from rest
    with pytest.raises(Exception, match="must increase"):
        buffer.extend([{"time_from_start_s": 1.0, "positions": [1.0], "velocities": [0.0]}])


def test_a_replacement_drops_the_points_after_its_switch_time_and_keeps_the_velocity() -> None:
    buffer = TrajectoryBuffer()
    buffer.extend([{"time_from_start_s": t, "positions": [t * t / 2], "velocities": [t]} for t in (0.0, 0.5, 1.0)]
                  + [{"time_from_start_s": 2.0, "positions": [1.0], "velocities": [0.0]}])
    # from t = 0.5 on: the same state there, then on at constant speed
    late, jump = buffer.replace_from(0.5, [{"time_from_start_s": 0.5, "positions": [0.125], "velocities": [0.5]},
                                           {"time_from_start_s": 1.5, "positions": [0.625], "velocities": [0.5]}])
    assert (late, jump) == (0.0, 0.0)
    assert buffer.times == [0.0, 0.5, 1.5] and buffer.sample(1.0) == pytest.approx([0.375])
    assert buffer.velocity(1.0) == pytest.approx([0.5])
    buffer.motion_t = 1.0  # the next one comes late: the controller switches where it is, the jump is measured
    late, jump = buffer.replace_from(0.6, [{"time_from_start_s": 0.6, "positions": [0.175], "velocities": [0.5]},
                                           {"time_from_start_s": 1.6, "positions": [0.475], "velocities": [0.0]}])
    assert late == pytest.approx(0.4) and jump > 0.1
