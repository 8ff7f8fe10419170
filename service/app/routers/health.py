"""Liveness probe."""

from __future__ import annotations

from fastapi import APIRouter

from service.app.schemas import HealthResponse

router = APIRouter(tags=["health"])


@router.get("/healthz", summary="Liveness probe")
def healthz() -> HealthResponse:
    """Answers while the process is serving."""
    return HealthResponse()
