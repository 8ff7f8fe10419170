"""``C2GClient``: the c2g service over HTTP (httpx) and its ``/plan/stream`` WebSocket (websockets)."""

from __future__ import annotations

import json
import time
import uuid
from collections.abc import AsyncIterator, Sequence
from typing import Any

import httpx
import websockets

from c2g_client.errors import C2GAPIError, C2GBusyError
from c2g_client.models import PlanResult, RandomScene, RobotInfo, Waypoint, WorkspaceInfo

WorkspaceLike = str | WorkspaceInfo | dict[str, Any]
"""A workspace id, a WorkspaceInfo, or obstacles inline ({"points"} | {"boxes", "spheres", "cylinders"} |
{"depth_image"})."""


def _workspace_ref(workspace: WorkspaceLike) -> dict[str, Any]:
    if isinstance(workspace, WorkspaceInfo):
        return {"id": workspace.id}
    if isinstance(workspace, str):
        return {"id": workspace}
    return dict(workspace)


def retry_after_s(response: httpx.Response, default_s: float = 1.0) -> float:
    """The response's Retry-After in seconds (the delay form; ``default_s`` when absent or a date)."""
    try:
        return max(0.0, float(response.headers.get("retry-after", default_s)))
    except ValueError:
        return default_s


def _raise_for(response: httpx.Response) -> None:
    if response.is_success:
        return
    try:
        detail = response.json().get("detail", response.text)
    except (ValueError, AttributeError):
        detail = response.text
    if response.status_code == 503:
        raise C2GBusyError(503, str(detail), retry_after_s(response))
    raise C2GAPIError(response.status_code, str(detail))




class C2GClient:
    """A client of one c2g service. ``api_key``: sent as ``Authorization: Bearer <key>``. A 503 (every planning
    slot busy, or the shared workspace store unreachable) is retried after its ``Retry-After``, at most
    ``max_retries`` times and ``max_retry_wait_s`` seconds of waiting in all (0 turns retrying off); then
    C2GBusyError. Use as a context manager (or call ``close``) to release its connection pool."""

    def __init__(self, base_url: str = "http://127.0.0.1:8000", api_key: str | None = None,
                 timeout_s: float = 60.0, max_retries: int = 3, max_retry_wait_s: float = 10.0) -> None:
        self.base_url = base_url.rstrip("/")
        self.headers = {"Authorization": f"Bearer {api_key}"} if api_key else {}
        self.max_retries, self.max_retry_wait_s = max_retries, max_retry_wait_s
        self._http = httpx.Client(base_url=self.base_url, headers=self.headers, timeout=timeout_s)

    def _send(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        """One request, retried on 503 after Retry-After (bounded by max_retries and max_retry_wait_s)."""
        waited = 0.0
        for attempt in range(self.max_retries + 1):
            response = self._http.request(method, path, **kwargs)
            if response.status_code != 503 or attempt == self.max_retries:
                return response
            delay = retry_after_s(response)
            if waited + delay > self.max_retry_wait_s:
                return response
            time.sleep(delay)
            waited += delay
        return response

    def __enter__(self) -> C2GClient:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    def _get(self, path: str) -> Any:
        response = self._send("GET", path)
        _raise_for(response)
        return response.json()

    def _post(self, path: str, body: dict[str, Any]) -> Any:
        response = self._send("POST", path, json=body)
        _raise_for(response)
        return response.json()

    def ready(self) -> dict[str, Any]:
        """``/readyz``: model versions by robot and the robots without a model."""
        return self._get("/readyz")

    def robots(self) -> list[str]:
        return self._get("/robots")["robots"]

    def robot(self, name: str) -> RobotInfo:
        return RobotInfo.from_json(self._get(f"/robots/{name}"))

    def create_workspace(self, robot: str, points: Sequence[Sequence[float]] | None = None,
                         boxes: Sequence[dict] | None = None, spheres: Sequence[dict] | None = None,
                         depth_image: dict | None = None, filter_self: bool = False,
                         config: Sequence[float] | None = None,
                         cylinders: Sequence[dict] | None = None) -> WorkspaceInfo:
        """Cache obstacles on the server (encoded once): ``points`` (N, 3) m, or primitives: ``boxes`` ({"center",
        "size", "yaw"}), ``spheres`` ({"center", "radius"}) and ``cylinders`` ({"center", "radius", "height"}, axis
        along z), or a ``depth_image`` (see the API docs)."""
        body: dict[str, Any] = {"robot": robot}
        if points is not None:
            body["points"] = [list(map(float, p)) for p in points]
        if boxes is not None:
            body["boxes"] = list(boxes)
        if spheres is not None:
            body["spheres"] = list(spheres)
        if cylinders is not None:
            body["cylinders"] = list(cylinders)
        if depth_image is not None:
            body["depth_image"] = depth_image
        if filter_self:
            body["filter_self"], body["config"] = True, list(config or [])
        return WorkspaceInfo.from_json(self._post("/workspaces", body))

    def get_workspace(self, workspace_id: str) -> WorkspaceInfo:
        return WorkspaceInfo.from_json(self._get(f"/workspaces/{workspace_id}"))

    def delete_workspace(self, workspace_id: str) -> None:
        _raise_for(self._send("DELETE", f"/workspaces/{workspace_id}"))

    @staticmethod
    def plan_request(robot: str, workspace: WorkspaceLike, start: Sequence[float],
                     goal: Sequence[float] | None = None, goals: Sequence[Sequence[float]] | None = None,
                     timeout_ms: float | None = None, fallback: bool | None = None, smooth: bool | None = None,
                     time_parameterize: bool | None = None, use_model: bool | None = None,
                     velocity_scaling: float | None = None, acceleration_scaling: float | None = None,
                     sample_interval_s: float | None = None, joins: str | None = None) -> dict[str, Any]:
        """The JSON body of ``POST /plan``; options left None take the server's defaults (see the API's
        PlanOptionsSpec: ``timeout_ms`` ms, ``velocity_scaling``/``acceleration_scaling`` in (0, 1] of the joint
        limits, ``sample_interval_s`` s; ``joins``, for trajectory streams: ``"velocity"`` or ``"at_rest"``)."""
        given = {"timeout_ms": timeout_ms, "fallback": fallback, "smooth": smooth,
                 "time_parameterize": time_parameterize, "use_model": use_model,
                 "velocity_scaling": velocity_scaling, "acceleration_scaling": acceleration_scaling,
                 "sample_interval_s": sample_interval_s,
                 "joins": joins}  # the server's PlanOptionsSpec: tests/clients/test_models.py
        options = {name: value for name, value in given.items() if value is not None}
        body: dict[str, Any] = {"robot": robot, "workspace": _workspace_ref(workspace),
                                "start": [float(v) for v in start], "options": options}
        if goal is not None:
            body["goal"] = [float(v) for v in goal]
        if goals is not None:
            body["goals"] = [[float(v) for v in g] for g in goals]
        return body

    def plan(self, robot: str, workspace: WorkspaceLike, start: Sequence[float], goal: Sequence[float] | None = None,
             goals: Sequence[Sequence[float]] | None = None, **options: Any) -> PlanResult:
        """Plan from ``start`` to ``goal`` (or the best of ``goals``); options: those of ``plan_request``. Planning
        outcomes come back as ``status``; bad requests raise."""
        return self.send_plan(self.plan_request(robot, workspace, start, goal, goals, **options))

    def send_plan(self, body: dict[str, Any]) -> PlanResult:
        """``POST /plan`` with a body from ``plan_request``."""
        return PlanResult.from_json(self._post("/plan", body))

    def cost(self, robot: str, workspace: WorkspaceLike, starts: Sequence[Sequence[float]],
             goals: Sequence[Sequence[float]]) -> list[float]:
        """The learned cost-to-go (rad) of each (start, goal) pair (one start or one goal pairs with all)."""
        body = {"robot": robot, "workspace": _workspace_ref(workspace),
                "starts": [[float(v) for v in s] for s in starts], "goals": [[float(v) for v in g] for g in goals]}
        return self._post("/cost", body)["costs"]

    def check(self, robot: str, workspace: WorkspaceLike, configurations: Sequence[Sequence[float]]) -> list[bool]:
        """Per configuration (rad): True where the robot collides (FCL) with the workspace, the table or itself."""
        body = {"robot": robot, "workspace": _workspace_ref(workspace),
                "configurations": [[float(v) for v in q] for q in configurations]}
        return self._post("/check", body)["in_collision"]

    def random_scene(self, robot: str, seed: int = 0) -> RandomScene:
        """The robot's seeded random scene (cached on the server) and a far-apart start and goal in it."""
        return RandomScene.from_json(self._post("/scenes/random", {"robot": robot, "seed": int(seed)}))

    def geometry(self, robot: str) -> dict[str, Any]:
        """The robot's collision shapes per link and its table (``GET /robots/{name}/geometry``)."""
        return self._get(f"/robots/{robot}/geometry")

    def forward_kinematics(self, robot: str, configurations: Sequence[Sequence[float]]) -> list:
        """Link poses (B, L, 4, 4) in the base frame (m) for configurations (B, dof) rad, as nested lists."""
        body = {"configurations": [[float(v) for v in q] for q in configurations]}
        return self._post(f"/robots/{robot}/fk", body)["poses"]

    def workspace_points(self, workspace: WorkspaceLike, max_points: int = 4096) -> list[list[float]]:
        """The obstacle points (m) the server holds for a cached workspace (an even subsample above max_points)."""
        workspace_id = _workspace_ref(workspace)["id"]
        response = self._send("GET", f"/workspaces/{workspace_id}/points", params={"max_points": max_points})
        _raise_for(response)
        return response.json()["points"]

    @property
    def ws_url(self) -> str:
        return self.base_url.replace("https://", "wss://", 1).replace("http://", "ws://", 1) + "/plan/stream"

    async def stream(self, robot: str, workspace: WorkspaceLike, start: Sequence[float],
                     goal: Sequence[float] | None = None, goals: Sequence[Sequence[float]] | None = None,
                     request_id: str | None = None, **options: Any) -> AsyncIterator[Waypoint | PlanResult]:
        """Plan over ``/plan/stream``: yields each FCL-validated ``Waypoint`` in order, then the ``PlanResult``
        (its ``waypoints`` are the streamed rows). A server ``error`` message raises C2GAPIError. Leaving the
        loop early closes the connection, which cancels the plan on the server."""
        request_id = request_id or uuid.uuid4().hex[:12]
        body = self.plan_request(robot, workspace, start, goal, goals, **options)
        body["request_id"] = request_id
        rows: list[list[float]] = []
        async with websockets.connect(self.ws_url, additional_headers=self.headers, max_size=None) as connection:
            await connection.send(json.dumps(body))
            async for text in connection:
                message = json.loads(text)
                if message.get("request_id") != request_id:
                    continue
                kind = message["type"]
                if kind == "waypoint":
                    rows.append(message["q"])
                    yield Waypoint(request_id, message["seq"], message["q"])
                elif kind == "result":
                    yield PlanResult.from_json(message, waypoints=rows)
                    return
                elif kind == "error":
                    raise C2GAPIError(message["status_code"], message["detail"])
                elif kind == "cancelled":
                    raise C2GAPIError(499, f"request {request_id!r} was cancelled")
