"""``POST /scenes/random``: a seeded random workspace and a far-apart query, for trying the planner (the viewer's
"random scene")."""

from __future__ import annotations

from fastapi import APIRouter

from service.app.content_type import JSONBodyRoute
from service.app.dependencies import StateDep
from service.app.requests import RandomSceneRequest
from service.app.scenes import random_scene
from service.app.schemas import RandomSceneResponse

router = APIRouter(prefix="/scenes", tags=["workspaces"], route_class=JSONBodyRoute)  # JSON bodies only (415)


@router.post("/random", summary="A seeded random scene and query", responses={
    404: {"description": "Unknown robot (or one without a scene family); the detail lists the valid names."},
    422: {"description": "Malformed request, or no free far-apart query in the scene (try another seed)."},
    503: {"description": "Every planning slot is busy; see Retry-After."}})
async def post_random_scene(body: RandomSceneRequest, state: StateDep) -> RandomSceneResponse:
    """The robot's paper-style random scene for ``seed`` (cached like ``POST /workspaces``; the same seed gives
    the same workspace id) and a start and goal drawn with the same seed, free by FCL and far apart."""
    return await state.pool.run(lambda: random_scene(state, body))
