"""The viewer's endpoints over real HTTP: the page and its files, random scenes, geometry, forward kinematics,
collision flags and workspace points; good inputs and bad ones."""

from __future__ import annotations

import json
import math
import re

import httpx
import numpy as np
import pytest

from service.app.requests import OBSTACLE_SPECS
from service.robots import load_robot
from service.scenes import random_workspace

from .conftest import OPEN, RunningServer


def test_the_viewer_page_loads_its_modules_and_three_from_the_service(http: httpx.Client) -> None:
    page = http.get("/viewer")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert '"three": "/viewer/static/vendor/three.bundle.min.js"' in page.text
    for name in ("viewer.js", "api.js", "path.js", "geometry.js", "view3d.js", "view2d.js", "costmap.js",
                 "viewer.css", "vendor/three.bundle.min.js", "vendor/three.LICENSE"):
        response = http.get(f"/viewer/static/{name}")
        assert response.status_code == 200, name
        assert len(response.content) > 200, name
    assert "javascript" in http.get("/viewer/static/viewer.js").headers["content-type"]
    assert "OrbitControls" in http.get("/viewer/static/vendor/three.bundle.min.js").text
    assert "MIT License" in http.get("/viewer/static/vendor/three.LICENSE").text
    assert http.get("/viewer/static/nope.js").status_code == 404
    root = http.get("/", follow_redirects=False)
    assert root.status_code in (302, 307) and root.headers["location"] == "/viewer"


def test_the_viewer_draws_every_primitive_list_of_the_api(http: httpx.Client) -> None:
    geometry, view3d = http.get("/viewer/static/geometry.js").text, http.get("/viewer/static/view3d.js").text
    lists = json.loads(re.search(r"export const PRIMITIVE_LISTS = (\[[^\]]*\]);", geometry).group(1))
    assert lists == list(OBSTACLE_SPECS)
    meshes = re.search(r"export const OBSTACLE_MESHES = \{(.*?)\n\};", view3d, re.DOTALL).group(1)
    assert re.findall(r"^  (\w+): \(", meshes, re.MULTILINE) == lists


def test_a_random_scene_is_the_seeded_generator_cached_with_a_free_far_apart_query(http: httpx.Client) -> None:
    first = http.post("/scenes/random", json={"robot": "gen3", "seed": 7})
    assert first.status_code == 200, first.text
    scene = first.json()
    generated = random_workspace("gen3", 7).primitives
    assert len(scene["obstacles"]["boxes"]) == len(generated)
    assert scene["obstacles"]["boxes"][0]["center"] == pytest.approx(list(generated[0].center_m))
    assert scene["workspace"]["n_primitives"] == len(generated) and scene["workspace"]["has_model"]
    assert sum(abs(g - s) for g, s in zip(scene["goal"], scene["start"], strict=True)) >= 2 * math.pi
    assert scene["min_distance_rad"] == pytest.approx(2 * math.pi)
    flags = http.post("/check", json={"robot": "gen3", "workspace": {"id": scene["workspace"]["id"]},
                                      "configurations": [scene["start"], scene["goal"]]}).json()
    assert flags["in_collision"] == [False, False]
    again = http.post("/scenes/random", json={"robot": "gen3", "seed": 7}).json()
    assert again["workspace"]["id"] == scene["workspace"]["id"] and again["workspace"]["cached"]
    assert again["start"] == scene["start"] and again["goal"] == scene["goal"]
    other = http.post("/scenes/random", json={"robot": "gen3", "seed": 8}).json()
    assert other["workspace"]["id"] != scene["workspace"]["id"]
    # the obstacles are a valid workspace body: posting them finds the same cached workspace
    posted = http.post("/workspaces", json={"robot": "gen3", **scene["obstacles"]})
    assert posted.status_code == 200 and posted.json()["id"] == scene["workspace"]["id"]


def test_a_planar_random_scene_gives_circles_as_2d_spheres(http: httpx.Client) -> None:
    scene = http.post("/scenes/random", json={"robot": "planar2", "seed": 3}).json()
    assert "boxes" not in scene["obstacles"]
    assert all(len(s["center"]) == 2 for s in scene["obstacles"]["spheres"])
    assert scene["min_distance_rad"] == pytest.approx(math.pi)
    plan = http.post("/plan", json={"robot": "planar2", "workspace": {"id": scene["workspace"]["id"]},
                                    "start": scene["start"], "goal": scene["goal"]}).json()
    assert plan["status"] in ("success", "no_path")  # the query is free and far apart, not proven solvable


@pytest.mark.parametrize(("body", "status", "expected"), [
    ({"robot": "nope", "seed": 1}, 404, "planar2"),
    ({"robot": "gen3", "seed": -1}, 422, "seed"),
    ({"robot": "gen3", "seed": 1.5}, 422, "seed"),
    ({"robot": "gen3", "seed": "1"}, 422, "seed"),
    ({"robot": "gen3", "seed": 2**40}, 422, "seed"),
    ({"robot": "gen3", "seed": 1, "extra": 1}, 422, "extra"),
    ({"seed": 1}, 422, "robot"),
])
def test_bad_random_scene_requests_say_what_was_expected(http: httpx.Client, body: dict, status: int,
                                                         expected: str) -> None:
    response = http.post("/scenes/random", json=body)
    assert response.status_code == status
    assert expected in response.json()["detail"]


def test_geometry_lists_every_collision_shape_with_its_link_and_the_table(http: httpx.Client) -> None:
    robot = load_robot("gen3")
    geometry = http.get("/robots/gen3/geometry").json()
    assert geometry["link_names"] == list(robot.link_names)
    assert len(geometry["shapes"]) == len(robot.shapes)
    for shape, expected in zip(geometry["shapes"], robot.shapes, strict=True):
        assert shape["link"] == expected.link_name and shape["kind"] == expected.kind
        assert np.allclose(shape["origin"], expected.origin)
        assert shape["radius_m"] == pytest.approx(expected.radius_m)
    assert geometry["table"]["center_m"] == pytest.approx(list(robot.table.center_m))
    assert http.get("/robots/planar2/geometry").json()["table"] is None
    missing = http.get("/robots/nope/geometry")
    assert missing.status_code == 404 and "gen3" in missing.json()["detail"]


def test_forward_kinematics_is_the_planners_own(http: httpx.Client) -> None:
    robot = load_robot("gen3")
    q = np.random.default_rng(0).uniform(robot.joint_limits_rad[:, 0], robot.joint_limits_rad[:, 1], (5, 7))
    answer = http.post("/robots/gen3/fk", json={"configurations": q.tolist()}).json()
    assert answer["link_names"] == list(robot.link_names)
    assert np.allclose(answer["poses"], robot.forward_kinematics(q), atol=1e-6)


@pytest.mark.parametrize(("configurations", "expected"), [
    ([[0.0, 0.0, 0.0]], "shape (B, 2)"),
    ([[0.0, 9.0]], "outside its limits"),
    ([], "at least 1"),
    ([[0.0, "a"]], "valid number"),
])
def test_bad_forward_kinematics_requests_say_what_was_expected(http: httpx.Client, configurations: list,
                                                               expected: str) -> None:
    response = http.post("/robots/planar2/fk", json={"configurations": configurations})
    assert response.status_code == 422
    assert expected in response.json()["detail"]


def test_fk_refuses_more_than_ten_thousand_configurations(http: httpx.Client) -> None:
    response = http.post("/robots/planar2/fk", json={"configurations": [[0.0, 0.0]] * 10_001})
    assert response.status_code == 422 and "10000" in response.json()["detail"]


def test_check_flags_collisions_with_fcl(http: httpx.Client) -> None:
    # OPEN: one circle of radius 0.1 m at (0.7, 0.7); planar2's first link is 0.5 m long
    wall = {"spheres": [{"center": [0.3, 0.0], "radius": 0.05}]}
    flags = http.post("/check", json={"robot": "planar2", "workspace": wall,
                                      "configurations": [[0.0, 0.0], [math.pi / 2, 0.0], [-math.pi / 2, 0.0]]})
    assert flags.status_code == 200, flags.text
    assert flags.json()["in_collision"] == [True, False, False]
    assert flags.json()["checker"] == "fcl"
    bad = http.post("/check", json={"robot": "planar2", "workspace": OPEN, "configurations": [[0.0]]})
    assert bad.status_code == 422 and "shape (B, 2)" in bad.json()["detail"]
    unknown = http.post("/check", json={"robot": "planar2", "workspace": {"id": "nope"},
                                        "configurations": [[0.0, 0.0]]})
    assert unknown.status_code == 404 and "unknown workspace" in unknown.json()["detail"]


def test_workspace_points_are_what_the_service_holds_subsampled_on_request(http: httpx.Client) -> None:
    points = np.random.default_rng(1).uniform(-1, 1, (3000, 3)).round(4)
    created = http.post("/workspaces", json={"robot": "gen3", "points": points.tolist()}).json()
    everything = http.get(f"/workspaces/{created['id']}/points", params={"max_points": 5000}).json()
    assert everything["n_points"] == 3000
    assert np.allclose(sorted(map(tuple, everything["points"])), sorted(map(tuple, points)), atol=1e-5)
    some = http.get(f"/workspaces/{created['id']}/points", params={"max_points": 100}).json()
    assert len(some["points"]) == 100 and some["n_points"] == 3000
    assert http.get(f"/workspaces/{created['id']}/points", params={"max_points": 0}).status_code == 422
    assert http.get("/workspaces/nope/points").status_code == 404


def test_openapi_documents_the_viewer_endpoints(api_server: RunningServer) -> None:
    paths = httpx.get(f"{api_server.base_url}/openapi.json").json()["paths"]
    for path in ("/viewer", "/scenes/random", "/check", "/robots/{name}/geometry", "/robots/{name}/fk",
                 "/workspaces/{workspace_id}/points"):
        assert path in paths, path
