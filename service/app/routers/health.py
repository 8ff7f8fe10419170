"""Liveness and readiness probes (open even when an API key is set)."""

from __future__ import annotations

from fastapi import APIRouter

from service.app.dependencies import StateDep
from service.app.schemas import HealthResponse, ReadyResponse, WorkspaceStoreState

router = APIRouter(tags=["health"])


@router.head("/healthz", include_in_schema=False)
@router.get("/healthz", summary="Liveness probe (HEAD too)")
def healthz() -> HealthResponse:
    """Answers while the process is serving."""
    return HealthResponse()


@router.head("/readyz", include_in_schema=False)
@router.get("/readyz", summary="Readiness probe (HEAD too)")
def readyz(state: StateDep) -> ReadyResponse:
    """Answers once every model in the store has been verified (sha256) and loaded; robots without a model
    are served with RRT-Connect and listed. Reports the shared workspace store's state (a PING, bounded by
    C2G_STORE_TIMEOUT_S) without failing on it: inline plans work while Redis is down."""
    models = state.models
    if state.store is None:
        store = WorkspaceStoreState(backend="local", state="up")
    else:
        up, error = state.store.state()
        store = WorkspaceStoreState(backend="redis", state="up" if up else "unavailable", url=state.store.url,
                                    error=error)
    return ReadyResponse(models={robot: model.version for robot, model in models.models.items()},
                         robots_without_model=list(models.robots_without_model), workspace_store=store)
