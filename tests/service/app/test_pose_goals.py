"""Pose goals over the real API: IK goal sets ranked by the learned cost-to-go, clear statuses when no
configuration fits, and 422s that name the bad field."""

from __future__ import annotations

import json

import httpx
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from .conftest import OPEN, OPEN_GOAL, OPEN_START, RunningServer
from .test_stream_trajectory import stream


def tool_pose(http: httpx.Client, robot: str, q: list[float], link: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) m and rotation (3, 3) of a link (default the last) at q, from the server's FK."""
    pose = np.array(http.post(f"/robots/{robot}/fk", json={"configurations": [q]}).json()["poses"][0][link])
    return pose[:3, 3], pose[:3, :3]


def test_a_planar_position_goal_plans_to_a_configuration_that_reaches_it(http: httpx.Client):
    position, _ = tool_pose(http, "planar2", OPEN_GOAL)
    body = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START,
            "goal_pose": {"position": position[:2].tolist(), "position_tolerance_m": 1e-3}}
    plan = http.post("/plan", json=body).json()
    assert plan["status"] == "success", plan
    assert plan["goal_index"] is None and "IK solutions" in plan["message"] and plan["timing_ms"]["ik"] > 0
    reached, _ = tool_pose(http, "planar2", plan["waypoints"][-1])
    assert np.linalg.norm(reached - position) <= 1e-3


def test_a_gen3_pose_goal_reaches_position_and_orientation_over_the_trajectory_stream(http: httpx.Client,
                                                                                     api_server: RunningServer):
    scene = http.post("/scenes/random", json={"robot": "gen3", "seed": 3}, timeout=60).json()
    position, rotation = tool_pose(http, "gen3", scene["goal"])
    quaternion = Rotation.from_matrix(rotation).as_quat().tolist()
    body = {"robot": "gen3", "workspace": {"id": scene["workspace"]["id"]}, "start": scene["start"],
            "goal_pose": {"link": "end_effector_link", "position": position.tolist(), "orientation_xyzw": quaternion,
                          "position_tolerance_m": 2e-3, "orientation_tolerance_rad": 0.02},
            "options": {"timeout_ms": 4000}}
    messages, _ = stream(api_server, body)
    result = messages[-1]
    assert result["type"] == "result" and result["status"] == "success" and result["reached_goal"], result
    final = [m for m in messages if m["type"] == "trajectory"][-1]["points"][-1]["positions"]
    reached, reached_rotation = tool_pose(http, "gen3", final)
    assert np.linalg.norm(reached - position) <= 2e-3
    angle = Rotation.from_matrix(reached_rotation @ rotation.T).magnitude()
    assert angle <= 0.02


def test_poses_nothing_fits_are_statuses_not_errors(http: httpx.Client):
    base = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START}
    far = http.post("/plan", json={**base, "goal_pose": {"position": [3.0, 3.0]}})
    assert far.status_code == 200 and far.json()["status"] == "pose_unreachable", far.text
    assert "no IK solution" in far.json()["message"] and far.json()["waypoints"] == []
    inside = http.post("/plan", json={**base, "goal_pose": {"position": [0.7, 0.7]}})  # the circle's centre
    assert inside.status_code == 200 and inside.json()["status"] == "goal_in_collision", inside.text


@pytest.mark.parametrize(("pose", "field"), [
    ({"position": [float("nan"), 0.5]}, "goal_pose.position.0"),
    ({"position": [0.5, 0.5], "orientation_xyzw": [0.0, 0.0, 0.5, 0.5]}, "goal_pose.orientation_xyzw: expected a unit"),
    ({"position": [0.5, 0.5], "link": "gripper"}, "goal_pose.link: unknown link 'gripper'"),
    ({"position": [0.5, 0.5], "position_tolerance_m": 0.0}, "goal_pose.position_tolerance_m"),
    ({"position": [0.5, 0.5], "orientation_tolerance_rad": -1.0}, "goal_pose.orientation_tolerance_rad"),
    ({"position": [0.5]}, "goal_pose.position"),
])
def test_bad_pose_goals_are_422_naming_the_field(http: httpx.Client, pose: dict, field: str):
    body = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START, "goal_pose": pose}
    response = http.post("/plan", content=json.dumps(body), headers={"Content-Type": "application/json"})
    assert response.status_code == 422 and field in response.json()["detail"], response.text


def test_a_spatial_robot_needs_three_coordinates(http: httpx.Client):
    body = {"robot": "arm3", "workspace": {"points": [[0.5, 0.5, 0.5]]}, "start": [0.0, 0.0, 0.0],
            "goal_pose": {"position": [0.3, 0.0]}}
    response = http.post("/plan", json=body)
    assert response.status_code == 422 and "goal_pose.position: expected 3 values" in response.json()["detail"]


def test_a_pose_goal_with_a_joint_goal_is_422(http: httpx.Client):
    body = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START, "goal": OPEN_GOAL,
            "goal_pose": {"position": [0.5, 0.5]}}
    response = http.post("/plan", json=body)
    assert response.status_code == 422 and "goal_pose" in response.json()["detail"]
