"""Prometheus metrics of one app (its own registry): requests by route and status, plans, cache, store, memory.

With ``PROMETHEUS_MULTIPROC_DIR`` set (``c2g-serve`` sets it up for C2G_WORKERS > 1) the values live in that
folder, one file per worker process, and ``/metrics`` answers their sum on whichever worker serves the scrape:
counters and histograms add up, gauges are summed over live workers; the per-process ``process_*`` families are
left out then (they would be one worker's share).
"""

from __future__ import annotations

import os
import re
import time

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, ProcessCollector, multiprocess
from starlette.routing import compile_path
from starlette.types import ASGIApp, Message, Receive, Scope, Send

MULTIPROC_ENV = "PROMETHEUS_MULTIPROC_DIR"
LATENCY_BUCKETS_S = (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0)


class ServiceMetrics:
    """The metrics families; ``registry`` is what ``GET /metrics`` exposes (process RSS and CPU included)."""

    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        self.multiprocess = bool(os.environ.get(MULTIPROC_ENV))
        if self.multiprocess:  # the families write to the shared folder; the registry reads every worker's files
            multiprocess.MultiProcessCollector(self.registry)
            registry = None
        else:
            registry = self.registry
            ProcessCollector(registry=registry)
        self.requests = Counter("c2g_http_requests", "HTTP requests by route template, method and status.",
                                ["route", "method", "status"], registry=registry)
        self.request_seconds = Histogram("c2g_http_request_duration_seconds", "HTTP request latency (s) by route "
                                         "template, method and status.", ["route", "method", "status"],
                                         buckets=LATENCY_BUCKETS_S, registry=registry)
        self.plans = Counter("c2g_plans", "Plans by robot, planner and status (REST and WebSocket).",
                             ["robot", "planner", "status"], registry=registry)
        self.plan_seconds = Histogram("c2g_plan_duration_seconds", "Planner time per plan (s), queueing excluded.",
                                      ["robot"], buckets=LATENCY_BUCKETS_S, registry=registry)
        self.cache_hits = Counter("c2g_workspace_cache_hits", "Workspace cache lookups that found the workspace.",
                                  registry=registry)
        self.cache_misses = Counter("c2g_workspace_cache_misses", "Workspace cache lookups that missed.",
                                    registry=registry)
        self.cache_size = Gauge("c2g_workspace_cache_entries", "Workspaces in the local caches (summed over "
                                "workers).", registry=registry, multiprocess_mode="livesum")
        self.plans_in_flight = Gauge("c2g_plans_in_flight", "Plans and encodings running or queued.",
                                     registry=registry, multiprocess_mode="livesum")
        self.spilled = Counter("c2g_plan_jobs_spilled", "Plan and encoding jobs that started on an extra thread "
                               "because every lane was busy for C2G_PLAN_SPILL_MS.", registry=registry)
        self.rejected = Counter("c2g_plans_rejected", "Requests refused with 503 (every planning slot busy).",
                                registry=registry)
        self.websockets = Gauge("c2g_websocket_connections", "Open /plan/stream connections.", registry=registry,
                                multiprocess_mode="livesum")
        self.store_fetches = Counter("c2g_workspace_store_fetches", "Shared store lookups of workspaces missing "
                                     "locally, by result (hit, stale: encoded again, missing, corrupt, "
                                     "unavailable).", ["result"], registry=registry)
        self.store_writes = Counter("c2g_workspace_store_writes", "Workspaces written to the shared store, by "
                                    "result (stored, too_large, unavailable).", ["result"], registry=registry)
        self.store_roadmap_fetches = Counter("c2g_roadmap_store_fetches", "Roadmap edge passes looked up with a "
                                             "fetched workspace, by result (hit: reused, missing, corrupt: "
                                             "refused).", ["result"], registry=registry)
        self.store_roadmap_writes = Counter("c2g_roadmap_store_writes", "Roadmap edge passes written to the shared "
                                            "store, by result (stored, too_large, unavailable).", ["result"],
                                            registry=registry)


def route_template(scope: Scope) -> str:
    """The template of the route that served (or would serve) the request: ``scope["route"]`` when routing
    recorded it, else the API path template (from the app's OpenAPI paths, its docs and schema URLs) that the
    path matches: answers given before routing (401, 413) and routes that do not record themselves
    (``/openapi.json``) keep their route; unknown paths are ``unmatched``, so they do not grow the label set."""
    route = getattr(scope.get("route"), "path", None)
    if route:
        return route
    path = scope.get("path", "")
    return next((template for template, pattern in _templates(scope.get("app")) if pattern.match(path)), "unmatched")


def _templates(app) -> list[tuple[str, re.Pattern]]:
    """(template, compiled regex) of every API path of ``app`` (a FastAPI app; cached on it)."""
    cached = getattr(getattr(app, "state", None), "route_templates", None)
    if cached is not None:
        return cached
    if not hasattr(app, "openapi"):
        return []
    paths = [*app.openapi().get("paths", {}), app.openapi_url, app.docs_url]
    templates = [(path, compile_path(path)[0]) for path in dict.fromkeys(filter(None, paths))]
    app.state.route_templates = templates
    return templates


class RequestMetricsMiddleware:
    """Counts every HTTP request by its route template (``unmatched`` for unknown paths) and status."""

    def __init__(self, app: ASGIApp, metrics: ServiceMetrics) -> None:
        self.app, self.metrics = app, metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        began = time.perf_counter()
        status = [500]

        async def send_with_status(message: Message) -> None:
            if message["type"] == "http.response.start":
                status[0] = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_with_status)
        finally:
            template = route_template(scope)
            method = scope.get("method", "")
            self.metrics.requests.labels(template, method, str(status[0])).inc()
            self.metrics.request_seconds.labels(template, method, str(status[0])).observe(time.perf_counter() - began)
