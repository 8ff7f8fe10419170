"""``c2g-bench limits``: a real server per kind, concurrent maximum-size requests, figures in JSON."""

from __future__ import annotations

import json

import pytest

from benchmarks.cli import main


def test_limits_smoke_run_writes_its_figures(tmp_path, capsys) -> None:
    out = tmp_path / "limits.json"
    assert main(["limits", "--kinds", "boxes,plan-goals", "--concurrency", "2", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["concurrency"] == 2 and [r["kind"] for r in report["results"]] == ["boxes", "plan-goals"]
    boxes, plan = report["results"]
    assert sorted(boxes["statuses"]) == [200, 201]  # the same obstacles twice: created, then found
    assert plan["statuses"] == [200, 200] and plan["timeout_ms"] == 100.0
    assert plan["worst_overrun_ms"] == max(plan["wall_ms"]) - 100.0
    for result in report["results"]:
        assert result["idle_rss_mb"] > 0 and result["peak_above_idle_mb"] >= 0
    assert "plan-goals" in capsys.readouterr().out


def test_unknown_kinds_are_refused_with_the_valid_names(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["limits", "--kinds", "teapot"])
    assert exit_.value.code == 2
    assert "expected names of depth-image, points" in capsys.readouterr().err
