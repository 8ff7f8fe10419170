"""``POST /plan`` and ``POST /cost`` over real HTTP: paths that pass FCL, outcomes as statuses, strict 4xx."""

from __future__ import annotations

import itertools

import fcl
import httpx
import numpy as np
import pytest

from service.collision import FCLCollisionChecker, check_motions
from service.collision.motion import MotionResolution
from service.robots import load_robot
from service.workspace import Circle, Workspace

from .conftest import OPEN, OPEN_GOAL, OPEN_START


@pytest.fixture(scope="module")
def open_id(api_server) -> str:
    response = httpx.post(f"{api_server.base_url}/workspaces", json={"robot": "planar2", **OPEN}, timeout=30)
    return response.json()["id"]


def plan_body(workspace: dict, **extra) -> dict:
    return {"robot": "planar2", "workspace": workspace, "start": OPEN_START, "goal": OPEN_GOAL,
            "options": {"timeout_ms": 2000}, **extra}


def test_plan_in_a_cached_workspace_returns_an_fcl_free_path(http: httpx.Client, open_id: str) -> None:
    response = http.post("/plan", json=plan_body({"id": open_id}))
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["status"] == "success" and body["planner"] in ("c2g", "c2g+rrtconnect")
    waypoints = np.array(body["waypoints"])
    np.testing.assert_allclose(waypoints[0], OPEN_START)
    np.testing.assert_allclose(waypoints[-1], OPEN_GOAL)
    assert body["workspace_id"] == open_id and body["goal_index"] == 0
    assert body["predicted_cost"] > 0 and body["length"] == pytest.approx(
        np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())
    assert {"queue", "workspace", "descent", "validate", "total"} <= set(body["timing_ms"])
    assert body["failed_stage"] is None
    assert len(body["segment_planners"]) == len(waypoints) - 1
    robot = load_robot("planar2")
    checker = FCLCollisionChecker(robot, Workspace.from_primitives([Circle((0.7, 0.7), 0.1)]))
    assert not check_motions(checker, waypoints[:-1], waypoints[1:], MotionResolution(adaptive=False)).any()


ARM3_CYLINDER = {"center": [0.45, 0.0, 0.3], "radius": 0.06, "height": 0.6}
ARM3_AROUND_START, ARM3_AROUND_GOAL = [-1.0, 1.0, 0.8], [1.0, 1.0, 0.8]  # the base turn between them hits it


def colliding_with_cylinder(robot, q: np.ndarray, cylinder: dict) -> np.ndarray:
    """Whether each configuration of q (B, dof) puts a link shape into the cylinder, checked with python-fcl
    directly (link poses from forward kinematics, the cylinder built here): independent of the service's FCL."""
    obstacle = fcl.CollisionObject(fcl.Cylinder(cylinder["radius"], cylinder["height"]),
                                   fcl.Transform(np.asarray(cylinder["center"], dtype=float)))
    shapes = {"capsule": lambda s: fcl.Capsule(s.radius_m, s.length_m),
              "cylinder": lambda s: fcl.Cylinder(s.radius_m, s.length_m), "sphere": lambda s: fcl.Sphere(s.radius_m)}
    links = [(shape, fcl.CollisionObject(shapes[shape.kind](shape), fcl.Transform())) for shape in robot.shapes]
    poses = robot.forward_kinematics(q)
    hits = np.zeros(len(q), dtype=bool)
    for row in range(len(q)):
        for shape, link in links:
            pose = poses[row, shape.link_index] @ shape.origin
            link.setTransform(fcl.Transform(pose[:3, :3], pose[:3, 3]))
            if fcl.collide(link, obstacle, fcl.CollisionRequest(), fcl.CollisionResult()):
                hits[row] = True
                break
    return hits


def densely(waypoints: np.ndarray, step_rad: float = 0.005) -> np.ndarray:
    """The path's configurations at most ``step_rad`` apart on every joint, ends included."""
    rows = [waypoints[:1]]
    for a, b in itertools.pairwise(waypoints):
        count = max(1, int(np.ceil(np.abs(b - a).max() / step_rad)))
        rows.append(a + np.linspace(0.0, 1.0, count + 1)[1:, None] * (b - a))
    return np.concatenate(rows)


def test_arm3_plans_around_a_cylinder_and_the_path_misses_it(http: httpx.Client) -> None:
    robot = load_robot("arm3")
    straight = densely(np.array([ARM3_AROUND_START, ARM3_AROUND_GOAL]))
    assert colliding_with_cylinder(robot, straight, ARM3_CYLINDER).any()  # the direct turn would hit it
    response = http.post("/plan", json={"robot": "arm3", "workspace": {"cylinders": [ARM3_CYLINDER]},
                                        "start": ARM3_AROUND_START, "goal": ARM3_AROUND_GOAL,
                                        "options": {"timeout_ms": 4000}})
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["status"] == "success", body
    waypoints = np.array(body["waypoints"])
    np.testing.assert_allclose(waypoints[0], ARM3_AROUND_START)
    np.testing.assert_allclose(waypoints[-1], ARM3_AROUND_GOAL)
    assert not colliding_with_cylinder(robot, densely(waypoints), ARM3_CYLINDER).any()


def test_inline_workspace_is_cached_under_the_same_id(http: httpx.Client, open_id: str) -> None:
    body = http.post("/plan", json=plan_body(OPEN)).json()
    assert body["workspace_id"] == open_id
    assert body["status"] == "success"


def test_goal_sets_and_time_parameterisation(http: httpx.Client, open_id: str) -> None:
    goals = [[np.pi / 4, 0.0], [0.7, 0.7], OPEN_GOAL]  # the first collides; either free one may be chosen
    body = http.post("/plan", json={"robot": "planar2", "workspace": {"id": open_id}, "start": OPEN_START,
                                    "goals": goals, "options": {"timeout_ms": 2000, "time_parameterize": True}}).json()
    assert body["status"] == "success"
    assert body["goal_index"] in (1, 2)
    # planar2's joints are continuous: a path across the ±π seam ends at the goal plus a multiple of 2π (docs/api.md)
    offset = np.subtract(body["waypoints"][-1], goals[body["goal_index"]])
    np.testing.assert_allclose(offset, 2 * np.pi * np.round(offset / (2 * np.pi)), atol=1e-9)
    times = body["times"]
    assert times["times_s"][0] == 0.0 and times["duration_s"] == times["times_s"][-1] > 0
    assert np.all(np.diff(times["times_s"]) > 0)
    assert len(times["positions_rad"]) == len(times["times_s"]) == len(times["velocities_rad_s"])
    limits = np.array(http.get("/robots/planar2").json()["velocity_limits_rad_s"])
    assert np.all(np.abs(times["velocities_rad_s"]) <= limits * (1 + 1e-6))


def test_planning_outcomes_are_200_with_a_status(http: httpx.Client, open_id: str) -> None:
    start_hits = http.post("/plan", json=plan_body({"id": open_id}, start=[np.pi / 4, 0.0])).json()
    assert (start_hits["status"], start_hits["planner"], start_hits["waypoints"]) == ("start_in_collision", "none", [])
    goal_hits = http.post("/plan", json=plan_body({"id": open_id}, goal=[np.pi / 4, 0.0])).json()
    assert goal_hits["status"] == "goal_in_collision"
    assert start_hits["failed_stage"] == goal_hits["failed_stage"] == "screen"  # the FCL check of start and goals


def test_cost_pairs_and_broadcasting(http: httpx.Client, open_id: str) -> None:
    goals = [[1.0, 1.0], [2.0, -1.0], [-2.0, 0.5]]
    many = http.post("/cost", json={"robot": "planar2", "workspace": {"id": open_id}, "starts": [OPEN_START],
                                    "goals": goals})
    assert many.status_code == 200, many.text
    costs = many.json()["costs"]
    assert len(costs) == 3 and all(c >= 0 for c in costs)
    pairs = http.post("/cost", json={"robot": "planar2", "workspace": {"id": open_id},
                                     "starts": [OPEN_START] * 3, "goals": goals}).json()["costs"]
    np.testing.assert_allclose(pairs, costs)
    plan = http.post("/plan", json=plan_body({"id": open_id})).json()
    assert plan["predicted_cost"] == pytest.approx(costs[1])
    assert many.json()["model_version"] == http.get("/readyz").json()["models"]["planar2"]


BAD_PLANS = [
    (dict(robot="nope"), 404, "unknown robot 'nope'; expected one of: planar2, arm3, gen3"),
    (dict(workspace={"id": "0123456789abcdef01234567"}), 404, "unknown workspace '0123456789abcdef01234567'"),
    (dict(start=[0.0, 0.0, 0.0]), 422, "start must be a list of 2 joint values for robot 'planar2'"),
    (dict(goal=[1.0]), 422, "goal must be a list of 2 joint values"),
    (dict(start=[]), 422, "start: List should have at least 1 item"),
    (dict(start=[4.0, 0.0]), 422, "is outside its limits"),
    (dict(start=["0", 0.0]), 422, "start.0: Input should be a valid number"),
    (dict(start=[True, 0.0]), 422, "start.0: Input should be a valid number"),
    (dict(goals=[[1.0, 1.0]]), 422, "give exactly one of goal (one configuration) or goals"),
    (dict(goal=None), 422, "give exactly one of goal"),
    (dict(goal=None, goals=[]), 422, "goals: List should have at least 1 item"),
    (dict(goal=None, goals=[[1.0, 1.0], [1.0]]), 422, "goals must be numbers of shape (B, 2)"),
    (dict(options={"timeout_ms": 0}), 422, "options.timeout_ms: Input should be greater than 0"),
    (dict(options={"timeout_ms": 60_000}), 422, "timeout_ms must be at most 5000 ms (C2G_MAX_TIMEOUT_MS)"),
    (dict(options={"smooth": "yes"}), 422, "options.smooth: Input should be a valid boolean"),
    (dict(options={"timeout": 10}), 422, "options.timeout: Extra inputs are not permitted"),
    (dict(planner="rrt"), 422, "planner: Extra inputs are not permitted"),
    (dict(workspace={}), 422, "give exactly one workspace form"),
    (dict(workspace={"id": "x", **OPEN}), 422, "give either a workspace id or obstacles, not both"),
    (dict(workspace={"points": [[0.5, 0.5, 0.5, 0.5]]}), 422, "points must have shape (N, 2) or (N, 3)"),
]


@pytest.mark.parametrize(("change", "status", "detail"), BAD_PLANS)
def test_bad_plan_requests_are_4xx_naming_what_was_expected(http: httpx.Client, open_id: str, change: dict,
                                                            status: int, detail: str) -> None:
    body = {**plan_body({"id": open_id}), **change}
    body = {k: v for k, v in body.items() if v is not None}
    response = http.post("/plan", json=body)
    assert response.status_code == status, response.text
    assert detail in response.json()["detail"]


@pytest.mark.parametrize("text", [
    "", "not json", "[]", "null", '{"robot": "planar2"}',
    '{"robot": "planar2", "workspace": {"id": "x"}, "start": [NaN, 0], "goal": [1, 1]}',
    '{"robot": "planar2", "workspace": {"id": "x"}, "start": [0, 0], "goal": [Infinity, 1]}',
    '{"robot": "planar2", "workspace": {"id": "x"}, "start": [0, 0], "goal": [1e999, 1]}',
    '{"robot": "planar2", "workspace": {"id": "x"}, "start": [0, 0], "goal": [1, 1], "options": null}',
    '{"robot": 7, "workspace": {"id": "x"}, "start": [0, 0], "goal": [1, 1]}',
])
def test_malformed_bodies_are_422_never_500(http: httpx.Client, text: str) -> None:
    response = http.post("/plan", content=text, headers={"content-type": "application/json"})
    assert response.status_code == 422, response.text
    assert response.json()["detail"]


def test_bad_cost_requests(http: httpx.Client, open_id: str) -> None:
    base = {"robot": "planar2", "workspace": {"id": open_id}, "starts": [OPEN_START], "goals": [OPEN_GOAL]}
    cases = [
        ({"starts": [OPEN_START] * 2, "goals": [OPEN_GOAL] * 3}, 422, "must have the same length, or one of them"),
        ({"goals": [[1.0, 1.0, 1.0]]}, 422, "goals must have shape (B, 2)"),
        ({"starts": []}, 422, "starts: List should have at least 1 item"),
        ({"robot": "gen3", "workspace": {"boxes": [{"center": [0.5, 0, 0.2], "size": [0.1, 0.1, 0.1]}]},
          "starts": [[0.0] * 7], "goals": [[0.1] * 7]}, None, "no model is served for robot 'gen3'"),
    ]
    for change, status, detail in cases:
        response = http.post("/cost", json={**base, **change})
        if status is None:  # gen3 may have a model by now
            if http.get("/robots/gen3").json()["model_version"] is not None:
                continue
            status = 404
        assert response.status_code == status, response.text
        assert detail in response.json()["detail"]


def test_unknown_routes_and_methods(http: httpx.Client) -> None:
    assert http.get("/plan").status_code == 405
    assert http.post("/nope", json={}).status_code == 404
    assert http.put("/workspaces/abc", json={}).status_code == 405
