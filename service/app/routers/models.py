"""The served models and their manifests."""

from __future__ import annotations

from fastapi import APIRouter

from service.app.dependencies import StateDep
from service.app.schemas import ModelInfo, ModelListResponse

router = APIRouter(prefix="/models", tags=["models"])


@router.get("", summary="List served models")
def list_models(state: StateDep) -> ModelListResponse:
    """Each robot's verified model with its manifest.json; robots without one plan with RRT-Connect."""
    models = state.models
    return ModelListResponse(
        models=[ModelInfo(robot=m.robot, version=m.version, manifest=m.manifest) for m in models.models.values()],
        robots_without_model=list(models.robots_without_model))
