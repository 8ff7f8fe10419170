"""``/openapi.json`` says what the service answers: one error shape, every status a route gives, request bodies
of the routes that read their own, robot names, links; and the answers match it (TestClient)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import fields

import jsonschema  # with schemathesis (dev extra)
import pytest
from fastapi import FastAPI, Request
from fastapi.testclient import TestClient
from pydantic import BaseModel

from service.app.limits import OPEN_PATHS
from service.app.main import create_app
from service.app.openapi import POOL_ROUTES, WORKSPACE_ID_TAKERS, install_openapi
from service.planner.stages import Stage, StageTimings
from service.robots import available_robot_names

BODY_ROUTES = {("post", "/workspaces"), ("post", "/plan"), ("post", "/cost"), ("post", "/check"),
               ("post", "/scenes/random"), ("post", "/robots/{name}/fk")}
ERROR_SCHEMA = {"$ref": "#/components/schemas/ErrorResponse"}
VALIDATION_SCHEMA = {"$ref": "#/components/schemas/ValidationErrorResponse"}


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    with TestClient(create_app(), raise_server_exceptions=False) as test_client:
        yield test_client


@pytest.fixture(scope="module")
def schema(client: TestClient) -> dict:
    return client.get("/openapi.json").json()


def operations(schema: dict) -> Iterator[tuple[str, str, dict]]:
    for path, item in schema["paths"].items():
        for method, operation in item.items():
            yield method, path, operation


def conforms(schema: dict, ref: dict, body: object) -> None:
    """jsonschema validation of ``body`` against ``ref`` (a $ref into the schema's components)."""
    jsonschema.Draft202012Validator({**ref, "components": schema["components"]}).validate(body)


def test_every_error_has_the_one_documented_shape(schema: dict) -> None:
    text = json.dumps(schema)
    assert "HTTPValidationError" not in text and '"ValidationError"' not in text
    assert "prefixItems" not in text  # tuples: OpenAPI 3.0-era validators (and schemathesis) refuse them
    errors = schema["components"]["schemas"]["ErrorResponse"]
    assert errors["properties"]["detail"]["type"] == "string" and errors["required"] == ["detail"]
    validation = schema["components"]["schemas"]["ValidationErrorResponse"]
    assert validation["properties"]["detail"]["type"] == "string" and validation["required"] == ["detail"]
    assert validation["properties"]["errors"]["type"] == "array"
    for method, path, operation in operations(schema):
        for status, response in operation["responses"].items():
            if status.startswith(("4", "5")):
                expected = VALIDATION_SCHEMA if status == "422" else ERROR_SCHEMA
                assert response["content"] == {"application/json": {"schema": expected}}, (method, path, status)


def test_statuses_are_documented_where_they_are_answered(schema: dict) -> None:
    for method, path, operation in operations(schema):
        responses = operation["responses"]
        if path in OPEN_PATHS:
            assert "401" not in responses and "security" not in operation, path
        else:
            assert responses["401"]["headers"]["WWW-Authenticate"], path
            assert "C2G_API_KEY" in responses["401"]["description"]
            assert {"apiKey": []} in operation["security"] and {} in operation["security"]  # key only when set
        has_body = (method, path) in BODY_ROUTES
        assert ("requestBody" in operation) == has_body, (method, path)
        if has_body:
            assert {"413", "415", "422"} <= set(responses), (method, path)
            assert operation["requestBody"]["required"] is True
            assert list(operation["requestBody"]["content"]) == ["application/json"]
        retried = (method, path) in POOL_ROUTES or (method, path) in WORKSPACE_ID_TAKERS  # busy, or store down
        assert ("503" in responses) == retried, (method, path)
        if "503" in responses:
            assert "Retry-After" in responses["503"]["headers"]
    workspaces = schema["paths"]["/workspaces"]["post"]["responses"]
    assert {"200", "201"} <= set(workspaces) and workspaces["200"]["content"] == workspaces["201"]["content"]
    assert "already cached" in workspaces["200"]["description"].lower()
    assert list(schema["paths"]["/metrics"]["get"]["responses"]["200"]["content"]) == ["text/plain"]
    assert list(schema["paths"]["/viewer"]["get"]["responses"]["200"]["content"]) == ["text/html"]
    assert schema["components"]["securitySchemes"]["apiKey"] == {
        "type": "http", "scheme": "bearer", "description": schema["components"]["securitySchemes"]["apiKey"][
            "description"]}


def test_request_bodies_of_the_heavy_routes_come_from_their_models(schema: dict) -> None:
    schemas = schema["components"]["schemas"]
    for path, model in (("/workspaces", "WorkspaceCreate"), ("/plan", "PlanRequest"), ("/cost", "CostRequest"),
                        ("/check", "CheckRequest")):
        body = schema["paths"][path]["post"]["requestBody"]["content"]["application/json"]["schema"]
        assert body == {"$ref": f"#/components/schemas/{model}"}
        assert "$defs" not in schemas[model]
    assert "WorkspaceRef" in schemas and "BoxSpec" in schemas and "#/$defs/" not in json.dumps(schema)


def test_robot_names_and_links(schema: dict) -> None:
    names = list(available_robot_names())
    for path in ("/robots/{name}", "/robots/{name}/urdf", "/robots/{name}/geometry"):
        (parameter,) = schema["paths"][path]["get"]["parameters"]
        assert parameter["schema"]["enum"] == names
    for model in ("WorkspaceCreate", "PlanRequest", "CostRequest", "CheckRequest", "RandomSceneRequest"):
        assert schema["components"]["schemas"][model]["properties"]["robot"]["enum"] == names, model
    links = schema["paths"]["/workspaces"]["post"]["responses"]["201"]["links"]
    get_id = schema["paths"]["/workspaces/{workspace_id}"]["get"]["operationId"]
    assert links[get_id] == {"operationId": get_id, "parameters": {"workspace_id": "$response.body#/id"}}
    assert len(schema["paths"]["/scenes/random"]["post"]["responses"]["200"]["links"]) == 3
    assert len(schema["paths"]["/robots"]["get"]["responses"]["200"]["links"]) == 4


@pytest.mark.parametrize(("method", "path", "template", "body", "status"), [
    # no body: the detail is a string (FastAPI's HTTPValidationError said an array)
    ("post", "/workspaces", "/workspaces", None, 422),
    ("get", "/workspaces/0/points?max_points=0", "/workspaces/{workspace_id}/points", None, 422),
    ("post", "/plan", "/plan", b'{"robot": "planar2", "start": [NaN]}', 422),
    ("post", "/robots/planar2/fk", "/robots/{name}/fk", b'{"configurations": [[0, 0, 0]]}', 422),  # detail only
    ("post", "/robots/planar2/fk", "/robots/{name}/fk", b"\xff", 422),
    ("get", "/robots/ur5", "/robots/{name}", None, 404),
    ("get", "/workspaces/0", "/workspaces/{workspace_id}", None, 404),
])
def test_real_errors_match_the_documented_schema(client: TestClient, schema: dict, method: str, path: str,
                                                 template: str, body: bytes | None, status: int) -> None:
    response = client.request(method, path, content=body,
                              headers={"content-type": "application/json"} if body is not None else {})
    assert response.status_code == status, response.text
    assert str(status) in schema["paths"][template][method]["responses"]
    assert isinstance(response.json()["detail"], str)
    conforms(schema, VALIDATION_SCHEMA if status == 422 else ERROR_SCHEMA, response.json())


def test_the_same_workspace_twice_is_201_then_200_both_documented(client: TestClient, schema: dict) -> None:
    body = {"robot": "planar2", "spheres": [{"center": [0.4, -0.6], "radius": 0.05}]}
    first, second = client.post("/workspaces", json=body), client.post("/workspaces", json=body)
    assert (first.status_code, second.status_code) == (201, 200)
    assert second.json()["cached"] is True and second.json()["id"] == first.json()["id"]
    for response in (first, second):
        conforms(schema, {"$ref": "#/components/schemas/WorkspaceResponse"}, response.json())


def test_robot_limits_are_fixed_length_lists(client: TestClient, schema: dict) -> None:
    limits = schema["components"]["schemas"]["RobotResponse"]["properties"]["joint_limits_rad"]
    assert limits["items"] == {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
    for name in available_robot_names():
        conforms(schema, {"$ref": "#/components/schemas/RobotResponse"}, client.get(f"/robots/{name}").json())
        conforms(schema, {"$ref": "#/components/schemas/RobotGeometryResponse"},
                 client.get(f"/robots/{name}/geometry").json())


class Inner(BaseModel):
    """A nested model: lands in $defs, which must move into components/schemas."""

    x: float


class Outer(BaseModel):
    name: str
    inner: Inner
    more: list[Inner] = []


def tiny_app() -> FastAPI:
    app = FastAPI()

    @app.post("/things")
    async def post_thing(request: Request) -> dict:  # reads its own body, as service.app.body does
        return Outer.model_validate_json(await request.body()).model_dump()

    @app.get("/healthz")
    def healthz() -> dict:
        return {}

    return app


def test_the_request_bodies_hook_documents_a_model_with_its_defs() -> None:
    app = tiny_app()
    assert "requestBody" not in app.openapi()["paths"]["/things"]["post"]  # FastAPI cannot know it
    install_openapi(app, {("POST", "/things"): Outer})
    schema = TestClient(app).get("/openapi.json").json()
    operation = schema["paths"]["/things"]["post"]
    assert operation["requestBody"] == {"required": True, "content": {"application/json": {
        "schema": {"$ref": "#/components/schemas/Outer"}}}}
    schemas = schema["components"]["schemas"]
    assert schemas["Outer"]["properties"]["inner"] == {"$ref": "#/components/schemas/Inner"}
    assert schemas["Outer"]["properties"]["more"]["items"] == {"$ref": "#/components/schemas/Inner"}
    assert "$defs" not in schemas["Outer"] and schemas["Inner"]["properties"]["x"]["type"] == "number"
    assert {"401", "413", "415", "422"} <= set(operation["responses"])
    assert "401" not in schema["paths"]["/healthz"]["get"]["responses"]
    conforms(schema, {"$ref": "#/components/schemas/Outer"}, {"name": "a", "inner": {"x": 1.0}})
    with pytest.raises(jsonschema.ValidationError):
        conforms(schema, {"$ref": "#/components/schemas/Outer"}, {"name": "a", "inner": {"x": "no"}})
    assert app.openapi() is app.openapi()  # built once


def test_the_hook_refuses_an_operation_that_no_route_has() -> None:
    with pytest.raises(ValueError, match=r"\('post', '/nope'\)"):
        install_openapi(tiny_app(), {("POST", "/nope"): Outer})
    with pytest.raises(ValueError, match=r"\('get', '/things'\)"):
        install_openapi(tiny_app(), {("GET", "/things"): Outer})


def test_plan_answers_document_their_stage_timings_and_failed_stage(client: TestClient, schema: dict) -> None:
    """``timing_ms`` keys are StageTimings' fields and ``failed_stage`` a Stage (service.planner.stages); a failed
    plan's answer names its stage and matches the schema."""
    summary = schema["components"]["schemas"]["PlanResponse"]["properties"]
    assert summary["timing_ms"]["propertyNames"]["enum"] == [f.name for f in fields(StageTimings)]
    (named, null) = summary["failed_stage"]["anyOf"]
    assert named["enum"] == [stage.value for stage in Stage] and null == {"type": "null"}
    body = {"robot": "planar2", "workspace": {"spheres": [{"center": [0.7, 0.7], "radius": 0.1}]},
            "start": [0.785398, 0.0], "goal": [2.0, -1.0]}
    answer = client.post("/plan", json=body).json()
    assert (answer["status"], answer["failed_stage"]) == ("start_in_collision", "screen")
    assert {"queue", "workspace", "copy_wait", "total"} <= set(answer["timing_ms"])
    conforms(schema, {"$ref": "#/components/schemas/PlanResponse"}, answer)
