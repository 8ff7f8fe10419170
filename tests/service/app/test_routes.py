"""The HTTP API through FastAPI's TestClient: status codes, bodies and error text."""

from __future__ import annotations

import hashlib
from collections.abc import Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient

from service import __version__
from service.app.main import create_app
from service.errors import InvalidConfigurationError
from service.robots import available_robot_names, load_robot


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    with TestClient(create_app()) as test_client:  # the context manager runs the lifespan
        yield test_client


def test_healthz(client: TestClient) -> None:
    response = client.get("/healthz")
    assert response.status_code == 200
    assert response.json() == {"status": "ok"}


def test_list_robots(client: TestClient) -> None:
    response = client.get("/robots")
    assert response.status_code == 200
    assert response.json() == {"robots": ["planar2", "arm3", "gen3"]}
    assert response.json()["robots"] == list(available_robot_names())


@pytest.mark.parametrize("name", available_robot_names())
def test_robot_fields_match_the_model(client: TestClient, name: str) -> None:
    robot = load_robot(name)
    response = client.get(f"/robots/{name}")
    assert response.status_code == 200
    body = response.json()
    assert body["name"] == name
    assert body["dof"] == robot.dof == len(body["joint_names"])
    assert body["joint_names"] == list(robot.joint_names)
    assert body["joint_types"] == list(robot.joint_types)
    np.testing.assert_allclose(body["joint_limits_rad"], robot.joint_limits_rad)
    np.testing.assert_allclose(body["velocity_limits_rad_s"], robot.velocity_limits_rad_s)
    np.testing.assert_allclose(body["acceleration_limits_rad_s2"], robot.acceleration_limits_rad_s2)
    assert body["workspace_dim"] == robot.workspace_dim
    assert body["urdf_sha256"] == robot.urdf_sha256
    assert body["description"] == robot.settings.description != ""


def test_gen3_has_seven_joints_and_kinova_velocity_limits(client: TestClient) -> None:
    body = client.get("/robots/gen3").json()
    assert body["dof"] == 7
    assert body["workspace_dim"] == 3
    assert len(body["joint_limits_rad"]) == 7
    assert all(lower < upper for lower, upper in body["joint_limits_rad"])
    np.testing.assert_allclose(body["velocity_limits_rad_s"][:4], [1.3963] * 4, atol=1e-4)


def test_planar2_is_two_dimensional(client: TestClient) -> None:
    body = client.get("/robots/planar2").json()
    assert body["dof"] == 2
    assert body["workspace_dim"] == 2


@pytest.mark.parametrize("path", ["/robots/nope", "/robots/nope/urdf", "/robots/GEN3"])
def test_unknown_robot_is_404_listing_valid_names(client: TestClient, path: str) -> None:
    response = client.get(path)
    assert response.status_code == 404
    assert response.headers["content-type"] == "application/json"
    detail = response.json()["detail"]
    assert "unknown robot" in detail
    for name in available_robot_names():
        assert name in detail
    name = path.split("/")[2]
    assert detail == f"unknown robot {name!r}; expected one of: planar2, arm3, gen3"


@pytest.mark.parametrize("name", available_robot_names())
def test_urdf_is_served_as_xml_matching_its_hash(client: TestClient, name: str) -> None:
    response = client.get(f"/robots/{name}/urdf")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("application/xml")
    assert response.text == load_robot(name).parsed.urdf_text
    assert "<robot" in response.text
    assert hashlib.sha256(response.content).hexdigest() == client.get(f"/robots/{name}").json()["urdf_sha256"]


def test_unknown_route_and_method_are_4xx(client: TestClient) -> None:
    assert client.get("/nope").status_code == 404
    assert client.post("/robots").status_code == 405
    assert client.delete("/robots/gen3").status_code == 405


def test_openapi_docs(client: TestClient) -> None:
    assert client.get("/docs").status_code == 200
    schema = client.get("/openapi.json").json()
    assert schema["info"]["title"] == "c2g motion planning service"
    assert schema["info"]["version"] == __version__
    assert {"/healthz", "/readyz", "/metrics", "/robots", "/robots/{name}", "/robots/{name}/urdf", "/models",
            "/workspaces", "/workspaces/{workspace_id}", "/plan", "/cost"} <= set(schema["paths"])
    plan = schema["paths"]["/plan"]["post"]
    assert {"404", "413", "422", "503"} <= set(plan["responses"])


def test_the_planning_routes_come_first(client: TestClient) -> None:
    """FastAPI matches routers in the order they were included (the schema lists paths in that order), twice per
    request: the planning routes, the hot ones, are included first so that a plan does not pay for matching the
    others."""
    paths = list(client.get("/openapi.json").json()["paths"])
    assert paths[:3] == ["/plan", "/cost", "/check"]


def test_heavy_state_is_built_once_at_start_up() -> None:
    app = create_app()
    assert not hasattr(app.state, "robots")
    with TestClient(app) as test_client:
        robots = app.state.robots
        assert list(robots) == list(available_robot_names())
        test_client.get("/robots/gen3")
        assert app.state.robots is robots
        assert robots["gen3"] is load_robot("gen3")


def test_domain_errors_map_to_422_and_bugs_to_500_without_traceback() -> None:
    app = create_app()

    @app.get("/raise-domain-error")
    def raise_domain_error() -> None:
        raise InvalidConfigurationError("expected q of shape (B, 7), got (3,)")

    @app.get("/raise-bug")
    def raise_bug() -> None:
        raise RuntimeError("secret internals")

    with TestClient(app, raise_server_exceptions=False) as test_client:
        response = test_client.get("/raise-domain-error")
        assert response.status_code == 422
        assert response.json() == {"detail": "expected q of shape (B, 7), got (3,)"}

        response = test_client.get("/raise-bug")
        assert response.status_code == 500
        assert response.json() == {"detail": "internal server error"}
        assert "Traceback" not in response.text
        assert "secret internals" not in response.text


FK_BODY = b'{"configurations": [[0.0, 0.0]]}'


@pytest.mark.parametrize("path", ["/robots/planar2/fk", "/scenes/random"])
@pytest.mark.parametrize("content_type", ["text/plain", "application/x-www-form-urlencoded", "multipart/form-data",
                                          None])
def test_a_json_body_under_another_content_type_is_415(client: TestClient, path: str,
                                                       content_type: str | None) -> None:
    body = FK_BODY if path.endswith("/fk") else b'{"robot": "planar2"}'
    headers = {} if content_type is None else {"content-type": content_type}
    response = client.post(path, content=body, headers=headers)  # was 422 "Input should be a valid dictionary"
    assert response.status_code == 415, response.text
    expected = "missing Content-Type" if content_type is None else f"unsupported Content-Type {content_type!r}"
    assert response.json() == {"detail": f"{expected}; expected application/json"}


@pytest.mark.parametrize("content_type", ["application/json", "application/json; charset=utf-8",
                                          "application/vnd.c2g+json"])
def test_json_content_types_are_accepted(client: TestClient, content_type: str) -> None:
    response = client.post("/robots/planar2/fk", content=FK_BODY, headers={"content-type": content_type})
    assert response.status_code == 200, response.text
    assert len(response.json()["poses"]) == 1


def test_a_body_free_post_without_content_type_names_the_missing_body(client: TestClient) -> None:
    response = client.post("/robots/planar2/fk")
    assert response.status_code == 422
    assert response.json()["detail"] == "body: Field required"


@pytest.mark.parametrize(("body", "detail"), [
    (b'{"configurations": "\xff"}', "request body is not valid UTF-8 (byte 0xff at offset 20); expected UTF-8 JSON"),
    (b"\xff\xfe{\x00}\x00", "request body is not valid UTF-8 (byte 0xff at offset 0); expected UTF-8 JSON"),
    (b'{"configurations": ' + b"[" * 40 + b"]" * 40 + b"}",
     "request body nests arrays/objects 41 deep; expected at most 32"),
    (b"[" * 100_000 + b"]" * 100_000, "request body nests arrays/objects 100000 deep; expected at most 32"),
    (b'{"configurations": [[1' + b"0" * 5000 + b", 0]]}",
     "request body is not JSON (Exceeds the limit (4300 digits) for integer string conversion..."),
], ids=["bad-utf8-in-a-string", "utf16", "41-deep", "100000-deep", "5000-digit-int"])
def test_bodies_that_are_not_utf8_json_or_too_deep_are_422_not_400(client: TestClient, body: bytes,
                                                                     detail: str) -> None:
    response = client.post("/robots/planar2/fk", content=body, headers={"content-type": "application/json"})
    assert response.status_code == 422, response.text  # FastAPI: 400 "There was an error parsing the body"
    assert set(response.json()) == {"detail"}
    assert response.json()["detail"].startswith(detail.removesuffix("..."))
