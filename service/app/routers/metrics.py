"""Prometheus exposition of the app's metrics."""

from __future__ import annotations

from fastapi import APIRouter, Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from service.app.dependencies import StateDep

router = APIRouter(tags=["metrics"])


@router.get("/metrics", summary="Prometheus metrics", response_class=Response)
def metrics(state: StateDep) -> Response:
    """Requests by route and status, plans by planner and status, cache hits and misses, shared store fetches and
    writes, process memory (one process only); with several workers, the sum over all of them."""
    return Response(generate_latest(state.metrics.registry), media_type=CONTENT_TYPE_LATEST)
