"""``GET /metrics``: Prometheus text with requests by route and status, plans, cache hits and misses, memory."""

from __future__ import annotations

import os

import httpx
from prometheus_client.parser import text_string_to_metric_families

from .conftest import OPEN, OPEN_GOAL, OPEN_START


def samples(http: httpx.Client) -> dict[tuple[str, tuple], float]:
    response = http.get("/metrics")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/plain")
    return {(s.name, tuple(sorted(s.labels.items()))): s.value
            for family in text_string_to_metric_families(response.text) for s in family.samples}


def test_counters_move_with_requests(http: httpx.Client) -> None:
    before = samples(http)
    workspace = http.post("/workspaces", json={"robot": "planar2", **OPEN}).json()["id"]
    for _ in range(2):
        assert http.post("/plan", json={"robot": "planar2", "workspace": {"id": workspace}, "start": OPEN_START,
                                        "goal": OPEN_GOAL}).status_code == 200
    assert http.get("/workspaces/not-there").status_code == 404
    assert http.get("/openapi.json").status_code == 200
    assert http.get("/no/such/path").status_code == 404
    after = samples(http)

    def delta(name: str, **labels: str) -> float:
        key = (name, tuple(sorted(labels.items())))
        return after.get(key, 0.0) - before.get(key, 0.0)

    assert delta("c2g_http_requests_total", route="/plan", method="POST", status="200") == 2
    assert delta("c2g_http_requests_total", route="/workspaces/{workspace_id}", method="GET", status="404") == 1
    assert delta("c2g_http_request_duration_seconds_count", route="/plan", method="POST", status="200") == 2
    assert delta("c2g_http_requests_total", route="/openapi.json", method="GET", status="200") == 1
    assert delta("c2g_http_requests_total", route="unmatched", method="GET", status="404") == 1
    planned = sum(value - before.get(key, 0.0) for key, value in after.items()
                  if key[0] == "c2g_plans_total" and ("robot", "planar2") in key[1] and ("status", "success") in key[1])
    assert planned == 2
    assert delta("c2g_workspace_cache_hits_total") >= 2  # both plans found the workspace
    assert delta("c2g_workspace_cache_misses_total") >= 1  # the unknown id
    assert after[("process_resident_memory_bytes", ())] > 10e6
    assert after[("c2g_workspace_cache_entries", ())] >= 1


def test_c2g_serve_sets_up_a_clean_multiprocess_folder(monkeypatch, tmp_path) -> None:
    """Several workers: a fresh folder (removed at exit by c2g-serve); a folder given is emptied of old values."""
    from service.app.cli import MULTIPROC_ENV, prepare_metrics_dir

    monkeypatch.setenv(MULTIPROC_ENV, "")  # recorded as unset: prepare_metrics_dir's own setting is undone too
    monkeypatch.delenv(MULTIPROC_ENV)
    assert prepare_metrics_dir(1) is None and MULTIPROC_ENV not in os.environ  # one worker: in-process metrics
    made = prepare_metrics_dir(2)
    assert made is not None and made.is_dir() and os.environ[MULTIPROC_ENV] == str(made)
    made.rmdir()
    given = tmp_path / "metrics"
    given.mkdir()
    (given / "counter_123.db").write_bytes(b"old run")
    (given / "keep.txt").write_text("not ours")
    monkeypatch.setenv(MULTIPROC_ENV, str(given))
    assert prepare_metrics_dir(2) is None
    assert sorted(p.name for p in given.iterdir()) == ["keep.txt"]
