"""The OpenAPI schema as the service answers: FastAPI's generated schema, completed after generation.

FastAPI documents a 422 as ``HTTPValidationError`` (``detail``: an array) and knows nothing of what the middleware
and the error handlers answer. ``install_openapi`` post-processes the generated schema so that it says what the
service does:
- every error is ``ErrorResponse`` (``{"detail": "<text>"}``); a 422 is ``ValidationErrorResponse`` (``detail``
  text plus, when pydantic refused the input, ``errors``);
- 401 on every route outside ``OPEN_PATHS`` (answered only when the service runs with ``C2G_API_KEY``), with an
  optional bearer security scheme;
- 413, 415 and 422 on every route with a body; 503 with ``Retry-After`` on the routes that take a plan slot and
  on those that look a workspace id up in the shared store;
- 200 beside 201 on ``POST /workspaces`` (the obstacles were already cached);
- the real media types of ``/metrics`` (Prometheus text) and ``/viewer`` (HTML);
- request bodies of routes that read their bodies themselves (``service.app.body``), from their pydantic models;
- the served robot names as the ``enum`` of every robot name a request takes (once the app has started), and
  links from the operations that create a workspace or list the robots to those that take their ids.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Callable, Mapping
from typing import Any

from fastapi import FastAPI
from pydantic import BaseModel

from service.app.content_type import MAX_JSON_DEPTH
from service.app.limits import OPEN_PATHS, OPEN_PREFIXES
from service.app.schemas import ErrorResponse, ValidationErrorResponse

COMPONENTS = "#/components/schemas/"
SECURITY_SCHEME = "apiKey"
POOL_ROUTES = frozenset({("post", "/workspaces"), ("post", "/plan"), ("post", "/cost"), ("post", "/check"),
                         ("post", "/scenes/random")})
"""Operations that take a plan slot (``state.pool``): they may answer 503 with Retry-After."""
MEDIA_TYPES = {("get", "/metrics"): "text/plain", ("get", "/viewer"): "text/html"}
"""Operations whose 200 is not JSON (FastAPI documents a bare ``Response`` without content)."""
HTTP_METHODS = ("get", "put", "post", "delete", "options", "head", "patch", "trace")

DESCRIPTIONS = {
    "401": "Missing or wrong API key: answered only when the service runs with C2G_API_KEY set; send "
           "'Authorization: Bearer <key>'.",
    "404": "Not found: the detail lists the valid choices.",
    "413": "Body larger than C2G_MAX_BODY_BYTES.",
    "415": "Content-Type is not application/json.",
    "422": f"Malformed request: not UTF-8 JSON, nested over {MAX_JSON_DEPTH} deep, or a value the schema or the "
           f"robot refuses; the detail names what was expected.",
    "503": "Every planning slot is busy, or the workspace is not on this worker and the shared store (C2G_REDIS_URL) "
           "is unreachable; retry after Retry-After seconds.",
}
RETRY_AFTER = {"Retry-After": {"description": "Seconds to wait before retrying (C2G_RETRY_AFTER_S).",
                               "schema": {"type": "integer"}}}
WWW_AUTHENTICATE = {"WWW-Authenticate": {"description": "Bearer", "schema": {"type": "string"}}}
ALREADY_CACHED = "Already cached: the same obstacles were created before (nothing was encoded; ``cached`` is true)."
WORKSPACE_ID_TAKERS = (("get", "/workspaces/{workspace_id}"), ("get", "/workspaces/{workspace_id}/points"),
                       ("delete", "/workspaces/{workspace_id}"))
ROBOT_NAME_TAKERS = (("get", "/robots/{name}"), ("get", "/robots/{name}/urdf"), ("get", "/robots/{name}/geometry"),
                     ("post", "/robots/{name}/fk"))
LINKS = {  # (method, path, status) of a response → (expression of the id in it, parameter, operations taking it)
    ("post", "/workspaces", "201"): ("$response.body#/id", "workspace_id", WORKSPACE_ID_TAKERS),
    ("post", "/workspaces", "200"): ("$response.body#/id", "workspace_id", WORKSPACE_ID_TAKERS),
    ("post", "/scenes/random", "200"): ("$response.body#/workspace/id", "workspace_id", WORKSPACE_ID_TAKERS),
    ("get", "/robots", "200"): ("$response.body#/robots/0", "name", ROBOT_NAME_TAKERS),
}

RequestBodies = Mapping[tuple[str, str], type[BaseModel]]


def install_openapi(app: FastAPI, request_bodies: RequestBodies | None = None) -> None:
    """Make ``app.openapi`` return the completed schema (built on first use, and once more when the lifespan has
    loaded the robots, whose names it then lists).

    ``request_bodies`` maps (method, path) (e.g. ``("POST", "/plan")``) to the pydantic model of a body that the
    route reads itself: its JSON schema becomes that operation's required ``application/json`` request body, with
    the model and its ``$defs`` in ``components/schemas``. Call after the routers are included (ValueError names a
    (method, path) that no route has).
    """
    bodies = {(method.lower(), path): model for (method, path), model in (request_bodies or {}).items()}
    app.openapi_schema = None
    generated = FastAPI.openapi(app)  # the operations as FastAPI sees them (it walks included routers itself)
    app.openapi_schema = None
    missing = sorted(key for key in bodies if key[1] not in generated.get("paths", {})
                     or key[0] not in generated["paths"][key[1]])
    if missing:
        raise ValueError(f"request_bodies name operations that no route has: {missing}; expected (method, path) "
                         f"of routes included in the app")

    built: dict[tuple[str, ...] | None, dict[str, Any]] = {}

    def openapi() -> dict[str, Any]:
        robots = getattr(app.state, "robots", None)  # set by the lifespan: the names are known once started
        names = tuple(robots) if robots else None
        if names not in built:
            app.openapi_schema = None
            built[names] = complete_schema(FastAPI.openapi(app), bodies, robot_names=names)
        app.openapi_schema = built[names]
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def complete_schema(schema: dict[str, Any], request_bodies: RequestBodies | None = None,
                    is_open: Callable[[str], bool] | None = None,
                    robot_names: tuple[str, ...] | None = None) -> dict[str, Any]:
    """A copy of FastAPI's generated ``schema`` with the service's errors, request bodies, media types, links and
    (given ``robot_names``) the robot names a request may take."""
    schema = copy.deepcopy(schema)
    is_open = is_open or _is_open_path
    components = schema.setdefault("components", {})
    schemas = components.setdefault("schemas", {})
    error_ref = add_model(schemas, ErrorResponse)
    validation_ref = add_model(schemas, ValidationErrorResponse)
    secured = False
    for (method, path), model in (request_bodies or {}).items():
        operation = schema["paths"][path][method.lower()]
        operation["requestBody"] = {"required": True,
                                    "content": {"application/json": {"schema": add_model(schemas, model)}}}
    for path, item in schema.get("paths", {}).items():
        for method, operation in item.items():
            if method not in HTTP_METHODS:
                continue
            responses = operation.setdefault("responses", {})
            if not is_open(path):
                _error(responses, "401", error_ref, WWW_AUTHENTICATE)
                operation["security"] = [{SECURITY_SCHEME: []}, {}]
                secured = True
            if "requestBody" in operation:
                _error(responses, "413", error_ref)
                _error(responses, "415", error_ref)
                responses.setdefault("422", {})
            if (method, path) in POOL_ROUTES or (method, path) in WORKSPACE_ID_TAKERS:
                _error(responses, "503", error_ref, RETRY_AFTER)
            for status in list(responses):
                if status == "422":
                    _error(responses, status, validation_ref)
                elif status.startswith(("4", "5")):
                    _error(responses, status, error_ref)
            if (method, path) in MEDIA_TYPES:
                responses.setdefault("200", {"description": "Successful Response"})["content"] = {
                    MEDIA_TYPES[method, path]: {"schema": {"type": "string"}}}
            if (method, path) == ("post", "/workspaces") and "201" in responses:
                responses["200"] = {**copy.deepcopy(responses["201"]), "description": ALREADY_CACHED}
            operation["responses"] = dict(sorted(responses.items()))
    _add_links(schema)
    if robot_names:
        _enumerate_robots(schema, list(robot_names))
    if secured:
        components.setdefault("securitySchemes", {})[SECURITY_SCHEME] = {
            "type": "http", "scheme": "bearer",
            "description": "The key the service was started with (C2G_API_KEY); without one, no key is needed."}
    _drop_unreferenced(schema, ("HTTPValidationError", "ValidationError"))
    return schema


def add_model(schemas: dict[str, Any], model: type[BaseModel]) -> dict[str, str]:
    """Put ``model``'s JSON schema (validation mode) and its ``$defs`` into ``schemas``; a ``$ref`` to it."""
    model_schema = model.model_json_schema(ref_template=COMPONENTS + "{model}")
    for name, definition in model_schema.pop("$defs", {}).items():
        schemas[name] = definition
    schemas[model.__name__] = model_schema
    return {"$ref": COMPONENTS + model.__name__}


def _is_open_path(path: str) -> bool:
    return path in OPEN_PATHS or path.startswith(OPEN_PREFIXES)


def _error(responses: dict[str, Any], status: str, ref: dict[str, str],
           headers: dict[str, Any] | None = None) -> None:
    response = responses.setdefault(status, {})
    response.setdefault("description", DESCRIPTIONS.get(status, "Error."))
    response["content"] = {"application/json": {"schema": dict(ref)}}
    if headers:
        response["headers"] = {**response.get("headers", {}), **headers}


def _add_links(schema: dict[str, Any]) -> None:
    paths = schema.get("paths", {})
    for (method, path, status), (expression, parameter, takers) in LINKS.items():
        response = paths.get(path, {}).get(method, {}).get("responses", {}).get(status)
        if response is None:
            continue
        links = response.setdefault("links", {})
        for taker_method, taker_path in takers:
            operation = paths.get(taker_path, {}).get(taker_method)
            if operation is not None and "operationId" in operation:
                links[operation["operationId"]] = {"operationId": operation["operationId"],
                                                   "parameters": {parameter: expression}}


def _enumerate_robots(schema: dict[str, Any], names: list[str]) -> None:
    """``enum`` on the ``{name}`` of /robots/... and on the ``robot`` of every request body (unknown names are
    still answered, with a 404 that lists these)."""
    schemas = schema.get("components", {}).get("schemas", {})
    for path, item in schema.get("paths", {}).items():
        for method, operation in item.items():
            if method not in HTTP_METHODS:
                continue
            for parameter in operation.get("parameters", ()):
                if path.startswith("/robots/{name}") and parameter.get("in") == "path" and parameter["name"] == "name":
                    parameter["schema"]["enum"] = names
            body = operation.get("requestBody", {}).get("content", {}).get("application/json", {}).get("schema", {})
            ref = body.get("$ref", "")
            target = schemas.get(ref.removeprefix(COMPONENTS)) if ref.startswith(COMPONENTS) else body
            robot = (target or {}).get("properties", {}).get("robot")
            if robot is not None and robot.get("type") == "string":
                robot["enum"] = names


def _drop_unreferenced(schema: dict[str, Any], names: tuple[str, ...]) -> None:
    schemas = schema.get("components", {}).get("schemas", {})
    for name in names:
        if name in schemas:
            rest = {key: value for key, value in schemas.items() if key != name}
            text = json.dumps({**schema, "components": {**schema["components"], "schemas": rest}})
            if f'"{COMPONENTS}{name}"' not in text:
                del schemas[name]
