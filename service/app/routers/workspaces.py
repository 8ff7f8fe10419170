"""Cached workspaces: obstacles encoded once (generated weights and collision structures), planned in many times."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from fastapi import APIRouter, Query, Request, Response

from service.app.body import read_json_body
from service.app.dependencies import StateDep
from service.app.planning import ResolvedWorkspace, create_workspace, workspace_response
from service.app.requests import WorkspaceCreate
from service.app.schemas import WorkspacePointsResponse, WorkspaceResponse
from service.app.shared_workspaces import find_workspace, forget_workspace

router = APIRouter(prefix="/workspaces", tags=["workspaces"])

NOT_FOUND = {404: {"description": "Unknown workspace (or robot); the detail lists the valid choices."}}
BUSY = {503: {"description": "Every planning slot is busy; see Retry-After."}}
STORE_DOWN = {503: {"description": "Not cached on this worker and the shared store (C2G_REDIS_URL) is unreachable; "
                                   "see Retry-After."}}


@router.post("", summary="Create (or find) a workspace", status_code=201, responses={**NOT_FOUND, **BUSY})
async def post_workspace(state: StateDep, request: Request, response: Response) -> WorkspaceResponse:
    """Encode the obstacles once and cache them (LRU, C2G_CACHE_SIZE); the same obstacles give the same id
    (200 then, 201 when new)."""
    with state.pool.reserve() as slot:
        body = await read_json_body(request, WorkspaceCreate, slot)
        resolved = await slot.run(lambda: create_workspace(state, body.robot, body))
    if resolved.cached:
        response.status_code = 200
    return workspace_response(resolved)


@router.get("/{workspace_id}", summary="A cached workspace", responses={**NOT_FOUND, **STORE_DOWN})
def get_workspace(workspace_id: str, state: StateDep) -> WorkspaceResponse:
    return workspace_response(ResolvedWorkspace(find_workspace(state, workspace_id), True, 0.0))


@router.get("/{workspace_id}/points", summary="A cached workspace's points",
            responses={**NOT_FOUND, **STORE_DOWN})
def get_workspace_points(workspace_id: str, state: StateDep,
                         max_points: Annotated[int, Query(ge=1, le=100_000)] = 4096) -> WorkspacePointsResponse:
    """The obstacle points (m) the model encoded and FCL checks (for drawing), at most ``max_points`` of them."""
    entry = find_workspace(state, workspace_id)
    points = entry.scene.workspace.points_m
    if len(points) > max_points:
        points = points[np.linspace(0, len(points) - 1, max_points).round().astype(np.intp)]
    return WorkspacePointsResponse(id=entry.id, robot=entry.robot, n_points=entry.n_points,
                                   points=points.round(5).tolist())


@router.delete("/{workspace_id}", summary="Drop a cached workspace", status_code=204,
               responses={**NOT_FOUND, **STORE_DOWN})
def delete_workspace(workspace_id: str, state: StateDep) -> Response:
    """Drop it from this worker and the shared store (other workers' copies age out of their LRU)."""
    forget_workspace(state, workspace_id)
    return Response(status_code=204)
