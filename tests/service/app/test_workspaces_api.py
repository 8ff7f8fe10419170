"""``/workspaces`` over real HTTP: the three forms, content-hash ids, LRU eviction, GET/DELETE, bad inputs."""

from __future__ import annotations

import httpx
import numpy as np
import pytest

from service.scenes import random_workspace
from service.workspace import Box, Circle, Cylinder, Sphere
from service.workspace.primitives import PRIMITIVE_CLASSES

from .conftest import API_LIMITS, OPEN

PRIMITIVE_EXAMPLES = {Box: Box((0.5, 0.0, 0.2), (0.1, 0.2, 0.3), 0.3), Sphere: Sphere((0.0, 0.5, 0.4), 0.08),
                      Cylinder: Cylinder((-0.4, 0.3, 0.3), 0.06, 0.5), Circle: Circle((0.6, -0.6), 0.1)}
"""One of every domain primitive (a new primitive without an example fails the test that uses them)."""


def test_points_give_a_content_hash_id_and_are_encoded_once(http: httpx.Client) -> None:
    points = random_workspace("planar2", 11).points_m
    first = http.post("/workspaces", json={"robot": "planar2", "points": points.tolist()})
    assert first.status_code == 201, first.text
    body = first.json()
    assert body["robot"] == "planar2" and body["n_points"] == len(points) and body["has_model"]
    assert body["encode_ms"] > 0 and body["cached"] is False
    shuffled = points[np.random.default_rng(0).permutation(len(points))]  # row order does not matter
    again = http.post("/workspaces", json={"robot": "planar2", "points": shuffled.tolist()})
    assert again.status_code == 200
    assert again.json()["id"] == body["id"] and again.json()["cached"] is True
    assert http.get(f"/workspaces/{body['id']}").json()["id"] == body["id"]


def test_boxes_spheres_and_circles(http: httpx.Client) -> None:
    gen3 = http.post("/workspaces", json={"robot": "gen3", "boxes": [{"center": [0.5, 0.0, 0.2],
                                                                      "size": [0.1, 0.2, 0.3], "yaw": 0.3}],
                                          "spheres": [{"center": [0.0, 0.5, 0.4], "radius": 0.1}]})
    assert gen3.status_code in (200, 201), gen3.text
    assert gen3.json()["n_primitives"] == 2 and gen3.json()["n_points"] == 2048
    planar = http.post("/workspaces", json={"robot": "planar2", **OPEN})
    assert planar.status_code in (200, 201) and planar.json()["n_primitives"] == 1


def test_every_domain_primitive_is_accepted_in_its_api_form(http: httpx.Client) -> None:
    assert set(PRIMITIVE_EXAMPLES) == set(PRIMITIVE_CLASSES)
    for primitive in PRIMITIVE_EXAMPLES.values():
        robot = "planar2" if primitive.dim == 2 else "gen3"
        response = http.post("/workspaces", json={"robot": robot, primitive.api_key: [primitive.to_api()]})
        assert response.status_code in (200, 201), (primitive, response.text)
        assert response.json()["n_primitives"] == 1
        points = http.get(f"/workspaces/{response.json()['id']}/points").json()["points"]
        # the server sampled this very primitive: its points lie on the surface (rounded to 10 µm)
        assert np.abs(primitive.signed_distance(np.asarray(points))).max() < 2e-5, primitive


def test_a_cylinder_workspace_is_its_own_id(http: httpx.Client) -> None:
    cylinder = {"center": [0.5, 0.0, 0.2], "radius": 0.05, "height": 0.4}
    first = http.post("/workspaces", json={"robot": "gen3", "cylinders": [cylinder]})
    again = http.post("/workspaces", json={"robot": "gen3", "cylinders": [cylinder]})
    taller = http.post("/workspaces", json={"robot": "gen3", "cylinders": [{**cylinder, "height": 0.41}]})
    assert first.status_code in (200, 201) and again.status_code == 200, (first.text, again.text)
    assert again.json()["id"] == first.json()["id"] != taller.json()["id"]


def test_depth_image_is_back_projected_and_self_filtered(http: httpx.Client) -> None:
    # a camera 2 m above the base looking straight down at the table plane z = 0 (0.05 m between pixels)
    width, height = 40, 40
    pose = [[1, 0, 0, 0.0], [0, -1, 0, 0], [0, 0, -1, 2.0], [0, 0, 0, 1]]
    image = {"width": width, "height": height, "depth_m": [2.0] * (width * height), "fx": 40.0, "fy": 40.0,
             "cx": width / 2, "cy": height / 2, "camera_pose": pose}
    plain = http.post("/workspaces", json={"robot": "gen3", "depth_image": image})
    assert plain.status_code in (200, 201), plain.text
    assert plain.json()["n_points"] == width * height
    # the points under the arm's base link are the robot itself: filter_self drops them
    filtered = http.post("/workspaces", json={"robot": "gen3", "depth_image": image, "filter_self": True,
                                              "config": [0.0] * 7})
    assert filtered.status_code in (200, 201), filtered.text
    assert 0 < filtered.json()["n_points"] < width * height
    assert filtered.json()["id"] != plain.json()["id"]


def test_delete_then_get_is_404(http: httpx.Client) -> None:
    created = http.post("/workspaces", json={"robot": "planar2", "spheres": [{"center": [0.2, -0.6],
                                                                              "radius": 0.05}]}).json()
    assert http.delete(f"/workspaces/{created['id']}").status_code == 204
    missing = http.get(f"/workspaces/{created['id']}")
    assert missing.status_code == 404
    detail = missing.json()["detail"]
    assert f"unknown workspace {created['id']!r}; expected an id returned by POST /workspaces" in detail
    assert http.delete(f"/workspaces/{created['id']}").status_code == 404


def test_least_recently_used_workspaces_are_evicted(http: httpx.Client) -> None:
    size = int(API_LIMITS["C2G_CACHE_SIZE"])
    ids = [http.post("/workspaces", json={"robot": "planar2", "spheres": [
        {"center": [0.6, -0.5 + 0.05 * k], "radius": 0.04}]}).json()["id"] for k in range(size + 1)]
    assert http.get(f"/workspaces/{ids[0]}").status_code == 404  # the oldest went
    assert all(http.get(f"/workspaces/{i}").status_code == 200 for i in ids[1:])


BAD_WORKSPACES = [
    ({"robot": "nope", "points": [[0.1, 0.2]]}, 404, "unknown robot 'nope'; expected one of: planar2, arm3, gen3"),
    ({"robot": "planar2", "points": []}, 422, "points: List should have at least 1 item"),
    ({"robot": "planar2"}, 422, "give exactly one workspace form"),
    ({"robot": "planar2", "points": [[0.1, 0.2]], "spheres": [{"center": [0, 0], "radius": 1}]}, 422,
     "got points, boxes/spheres"),
    ({"robot": "gen3", "points": [[0.1, 0.2]]}, 422, "points must have shape (N, 3)"),
    ({"robot": "gen3", "points": [[0.1, 0.2, 0.3], [0.1]]}, 422, "points must be a numeric array of shape (N, 3)"),
    ({"robot": "gen3", "points": [["a", 0.2, 0.3]]}, 422, "points.0.0: Input should be a valid number"),
    ({"robot": "planar2", "points": [[0.123456789, 0.2]] * 20_000}, 413, "request body exceeds 200000 bytes"),
    ({"robot": "gen3", "boxes": [], "spheres": []}, 422, "body: boxes and spheres are both empty; expected"),
    ({"robot": "gen3", "boxes": [{"center": [0, 0, 0], "size": [0.1, -0.1, 0.1]}]}, 422,
     "boxes.0.size.1: Input should be greater than 0"),
    ({"robot": "gen3", "boxes": [{"center": [0, 0], "size": [0.1, 0.1, 0.1]}]}, 422,
     "boxes.0.center: List should have at least 3 items"),
    ({"robot": "planar2", "boxes": [{"center": [0, 0, 0], "size": [0.1, 0.1, 0.1]}]}, 422,
     "give spheres with 2-D centres (circles)"),
    ({"robot": "gen3", "spheres": [{"center": [0, 0], "radius": 0.1}]}, 422, "expects 3-D centres"),
    ({"robot": "gen3", "spheres": [{"center": [0, 0, 0], "radius": 0.1, "colour": "red"}]}, 422,
     "spheres.0.colour: Extra inputs are not permitted"),
    ({"robot": "gen3", "cylinders": [{"center": [0, 0, 0], "radius": 0.1, "height": 0}]}, 422,
     "cylinders.0.height: Input should be greater than 0"),
    ({"robot": "gen3", "cylinders": [{"center": [0, 0, 0], "radius": -0.1, "height": 0.2}]}, 422,
     "cylinders.0.radius: Input should be greater than 0"),
    ({"robot": "gen3", "cylinders": [{"center": [0, 0], "radius": 0.1, "height": 0.2}]}, 422,
     "cylinders.0.center: List should have at least 3 items"),
    ({"robot": "gen3", "cylinders": [{"center": [0, 0, 999.9], "radius": 0.1, "height": 1.0}]}, 422,
     "cylinders.0: Cylinder reaches 1000.41 m from the base; expected obstacles within ±1000 m"),
    ({"robot": "gen3", "cylinders": [{"center": [0, 0, 0], "radius": 0.1}]}, 422,
     "cylinders.0.height: Field required"),
    ({"robot": "gen3", "cylinders": []}, 422, "body: cylinders is empty; expected at least one obstacle"),
    ({"robot": "planar2", "cylinders": [{"center": [0, 0, 0], "radius": 0.1, "height": 0.2}]}, 422,
     "plans in 2-D: give spheres with 2-D centres (circles); cylinders are 3-D"),
    ({"robot": "gen3", "depth_image": {"width": 2, "height": 2, "depth_m": [1.0] * 3, "fx": 1.0, "fy": 1.0,
                                       "cx": 1.0, "cy": 1.0, "camera_pose": np.eye(4).tolist()}}, 422,
     "depth_m has 3 values; expected width * height = 2 * 2 = 4"),
    ({"robot": "gen3", "depth_image": {"width": 1, "height": 1, "depth_m": [0.0], "fx": 1.0, "fy": 1.0,
                                       "cx": 1.0, "cy": 1.0, "camera_pose": np.eye(4).tolist()}}, 422,
     "the depth image gives no obstacle points"),
    ({"robot": "gen3", "depth_image": {"width": 1, "height": 1, "depth_m": [1.0], "fx": 1.0, "fy": 1.0,
                                       "cx": 1.0, "cy": 1.0, "camera_pose": (2 * np.eye(4)).tolist()}}, 422,
     "camera_pose must be a 4x4 homogeneous transform"),
    ({"robot": "gen3", "depth_image": {"width": 1, "height": 1, "depth_m": [1.0], "fx": 1.0, "fy": 1.0,
                                       "cx": 1.0, "cy": 1.0, "camera_pose": np.eye(4).tolist()},
      "filter_self": True}, 422, "filter_self needs a depth_image and the robot's config"),
    ({"robot": "gen3", "depth_image": {"width": 1, "height": 1, "depth_m": [1.0], "fx": 1.0, "fy": 1.0,
                                       "cx": 1.0, "cy": 1.0, "camera_pose": np.eye(4).tolist()},
      "filter_self": True, "config": [0.0] * 6}, 422, "config must be a list of 7 joint values"),
]


@pytest.mark.parametrize(("body", "status", "detail"), BAD_WORKSPACES)
def test_bad_workspaces_are_4xx_naming_what_was_expected(http: httpx.Client, body: dict, status: int,
                                                         detail: str | None) -> None:
    response = http.post("/workspaces", json=body)
    assert response.status_code == status, response.text
    if detail is not None:
        assert detail in response.json()["detail"]
        assert "Value error" not in response.json()["detail"]


def test_oversized_and_non_finite_clouds(http: httpx.Client) -> None:
    limit = int(API_LIMITS["C2G_MAX_POINTS"])
    rows = ",".join(["[0,0]"] * (limit + 1))  # compact enough to pass the body limit
    response = http.post("/workspaces", content=f'{{"robot": "planar2", "points": [{rows}]}}',
                         headers={"content-type": "application/json"})
    assert response.status_code == 422
    assert f"has {limit + 1} points; expected at most {limit} (C2G_MAX_POINTS)" in response.json()["detail"]
    for token in ("NaN", "Infinity", "-Infinity", "1e999"):
        response = http.post("/workspaces", content=f'{{"robot": "planar2", "points": [[0.5, {token}]]}}',
                             headers={"content-type": "application/json"})
        assert response.status_code == 422, token
        assert response.json()["detail"] == "points.0.1: Input should be a finite number"
        cylinder = f'{{"robot": "gen3", "cylinders": [{{"center": [0, 0, 0.2], "radius": 0.1, "height": {token}}}]}}'
        response = http.post("/workspaces", content=cylinder, headers={"content-type": "application/json"})
        assert response.status_code == 422, token
        assert response.json()["detail"] == "cylinders.0.height: Input should be a finite number"
