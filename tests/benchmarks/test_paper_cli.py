"""Smoke runs of ``c2g-bench paper``: every row runs on real scenes, --json holds the summaries and --records every
per-query record, and the markdown table and the plots are written."""

import json

import numpy as np
import pytest

from benchmarks.cli import main
from benchmarks.paper import ROW_LABELS

ROWS = {"planar2": {"c2g-pure-descent", "c2g", "astar", "rrt", "rrtconnect", "rrt-smooth", "prm", "prm-smooth"},
        "gen3": {"c2g-pure-descent", "c2g", "rrt", "rrtconnect", "rrt-smooth", "prm", "prm-smooth"}}
RECORD_KEYS = {"workspace_seed", "query", "start", "goal", "success", "time_ms", "length_rad", "checks"}
STAGES = {"encode", "descent", "validation", "total", "total_with_encode"}


@pytest.mark.parametrize(("robot", "workspaces", "queries", "reference", "timeout_ms"),
                         [("planar2", 2, 2, "astar", 300), ("gen3", 1, 1, "rrt-smooth", 1000)])
def test_paper_smoke_run_is_complete(tmp_path, capsys, robot, workspaces, queries, reference, timeout_ms):
    """timeout_ms: gen3's one query needs c2g and RRT-smooth to succeed for the example plot; 300 ms is too little
    for RRT-smooth on a loaded 2-core machine."""
    out, md, plots, raw = tmp_path / "paper.json", tmp_path / "paper.md", tmp_path / "plots", tmp_path / "raw.json"
    assert main(["paper", "--robot", robot, "--workspaces", str(workspaces), "--queries", str(queries),
                 "--timeout-ms", str(timeout_ms), "--prm-vertices", "300", "--json", str(out), "--md", str(md),
                 "--plots", str(plots), "--records", str(raw)]) == 0
    summary, report = json.loads(out.read_text()), json.loads(raw.read_text())
    assert not {"records", "example"} & set(summary) and summary["summary"] == report["summary"]
    assert summary["records_file"] == "raw.json" and summary["model"] == f"model_store/{robot}"
    assert report["length_reference"] == reference and report["options"]["prm_vertices"] == 300
    assert set(report["summary"]) == ROWS[robot] and set(report["records"]) == ROWS[robot]
    count = workspaces * queries
    seeds = set(report["workspace_seeds"])
    assert len(seeds) == workspaces and len(report["prm_build_ms"]["per_workspace"]) == workspaces
    for name in ROWS[robot]:
        records = report["records"][name]
        assert len(records) == count, name
        for record in records:
            assert set(record) >= RECORD_KEYS and record["workspace_seed"] in seeds
            assert record["time_ms"] >= 0 and record["checks"] >= 0
            assert (record["length_rad"] is None) == (not record["success"])
        summary = report["summary"][name]
        assert summary["queries"] == count and 0.0 <= summary["success_rate"] <= 1.0
        assert summary["time_ms"]["median"] <= summary["time_ms"]["p95"] + 1e-9
    # The same problems for every row, far apart.
    problems = [(r["workspace_seed"], r["start"], r["goal"]) for r in report["records"]["c2g"]]
    for name in ROWS[robot]:
        assert [(r["workspace_seed"], r["start"], r["goal"]) for r in report["records"][name]] == problems
    for _, start, goal in problems:
        assert np.abs(np.subtract(start, goal)).sum() >= report["options"]["min_l1_rad"] - 1e-9
    # c2g stages: encode, descent and validation apart and in total; pure descent is a part of the full plan.
    for name in ("c2g", "c2g-pure-descent"):
        assert set(report["summary"][name]["stage_ms"]) >= STAGES
        for record in report["records"][name]:
            stages = record["stages_ms"]
            assert stages["total_with_encode"] == pytest.approx(stages["total"] + stages["encode"])
            assert stages["encode"] > 0
    for pure, full in zip(report["records"]["c2g-pure-descent"], report["records"]["c2g"], strict=True):
        assert pure["time_ms"] <= full["time_ms"] + 1e-9 and pure["success"] == full["descent_reached_goal"]
    # The reference row's own normalised length is exactly 1 wherever it succeeded.
    ref = report["summary"][reference][f"length_vs_{reference}"]
    if ref is not None:
        assert ref["mean"] == pytest.approx(1.0) and ref["std"] == pytest.approx(0.0, abs=1e-12)
    table = md.read_text()
    for name in ROWS[robot]:
        assert f"| {ROW_LABELS[name]} |" in table
    for png in (f"paper-{robot}-times.png", f"paper-{robot}-trajectory.png"):
        assert (plots / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in capsys.readouterr().out
