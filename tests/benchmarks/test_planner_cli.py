"""Smoke run of ``c2g-bench planner``: every row runs on real scenes; --json holds the summaries, --records every
per-query record."""

import json

import numpy as np
import pytest

from benchmarks.cli import main
from benchmarks.planner import PlannerBenchmarkOptions, benchmark_scene_seeds, training_scene_seeds
from service.robots import SHIPPED_MODEL_STORE as MODEL_STORE

ROWS = {"c2g", "c2g-pure-descent", "greedy", "rrtconnect", "rrt-smooth", "astar"}


def test_planar2_smoke_run_is_complete(tmp_path, capsys):
    out, raw = tmp_path / "planner.json", tmp_path / "records.json"
    assert main(["planner", "--robot", "planar2", "--workspaces", "2", "--queries", "2", "--timeout-ms", "500",
                 "--json", str(out), "--records", str(raw)]) == 0
    summary, report = json.loads(out.read_text()), json.loads(raw.read_text())
    assert "records" not in summary and summary["records_file"] == "records.json"  # outside the repository: a name
    assert summary["summary"] == report["summary"] and summary["options"] == report["options"]
    assert set(report["summary"]) == ROWS and set(report["records"]) == ROWS
    for name in ROWS:
        records = report["records"][name]
        assert len(records) == 4, name
        for record in records:
            assert {"workspace_seed", "query", "start", "goal", "success", "time_ms", "length_rad"} <= set(record)
            assert record["time_ms"] >= 0 and (record["length_rad"] is None) == (not record["success"])
        summary = report["summary"][name]
        assert 0.0 <= summary["success_rate"] <= 1.0 and summary["time_ms"]["median"] >= 0
    for record in report["records"]["c2g"]:
        l1 = np.abs(np.subtract(record["start"], record["goal"])).sum()
        assert l1 >= np.pi - 1e-9
    assert report["encode_ms"]["median"] > 0 and report["model"] == "model_store/planar2"
    printed = capsys.readouterr().out
    assert "c2g-pure-descent" in printed and "wrote" in printed


def test_benchmark_refuses_workspaces_the_model_trained_on():
    forbidden = training_scene_seeds(MODEL_STORE / "planar2")
    assert len(forbidden) == 2000  # every workspace of the training dataset
    options = PlannerBenchmarkOptions(robot="planar2", workspaces=3)
    seeds = benchmark_scene_seeds(options, forbidden)
    assert len(seeds) == 3 and not forbidden.intersection(seeds)
    with pytest.raises(ValueError, match="were used to train the model"):
        benchmark_scene_seeds(options, forbidden | {seeds[1]})


def test_scene_families_run_each_family_and_print_the_comparison(tmp_path, capsys):
    out, md, raw = tmp_path / "families.json", tmp_path / "families.md", tmp_path / "families-records.json"
    assert main(["planner", "--robot", "planar2", "--workspaces", "1", "--queries", "2", "--timeout-ms", "300",
                 "--scenes", "random,circle-gaps", "--json", str(out), "--md", str(md), "--records", str(raw)]) == 0
    summary, report = json.loads(out.read_text()), json.loads(raw.read_text())
    assert all("records" not in sub for sub in summary["families"].values())
    for family, sub in summary["families"].items():  # the comparison table needs the summary only
        assert sub["summary"]["greedy"]["pure_time_ms_mean"] == pytest.approx(
            np.mean([r["pure_time_ms"] for r in report["families"][family]["records"]["greedy"]]))
    assert report["benchmark"] == "planner-families" and report["scenes"] == ["random", "circle-gaps"]
    for family, sub in report["families"].items():
        assert sub["options"]["scenes"] == family and set(sub["records"]) == ROWS
        assert len(sub["records"]["greedy"]) == 2
        for record in sub["records"]["greedy"]:
            assert 0 <= record["pure_time_ms"] <= record["time_ms"] + 1e-9
    # the circle-gaps queries differ from the random ones (other scenes, goals beyond the gaps)
    starts = {f: [r["start"] for r in sub["records"]["c2g"]] for f, sub in report["families"].items()}
    assert starts["random"] != starts["circle-gaps"]
    table = md.read_text()
    assert "| random | 2 |" in table and "| circle-gaps | 2 |" in table and table in capsys.readouterr().out


def test_unknown_scene_family_is_refused_with_the_valid_names(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["planner", "--robot", "planar2", "--scenes", "bookshelf"])
    assert exit_info.value.code == 2
    assert "--scenes: unknown scene family 'bookshelf' for robot 'planar2'" in capsys.readouterr().err


def test_baselines_none_screens_c2g_against_greedy_only(tmp_path, capsys):
    out = tmp_path / "screen.json"
    assert main(["planner", "--robot", "planar2", "--workspaces", "1", "--queries", "2", "--timeout-ms", "300",
                 "--scenes", "circle-gaps", "--baselines", "none", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert set(report["summary"]) == {"c2g", "c2g-pure-descent", "greedy"} and report["records_file"] is None
    assert report["options"]["baselines"] == [] and report["summary"]["greedy"]["queries"] == 2
    for bad in ("rrt-star", "astar,astar"):
        capsys.readouterr()
        with pytest.raises(SystemExit):
            main(["planner", "--robot", "planar2", "--baselines", bad, "--json", str(out)])
        assert ("--baselines: expected distinct names of rrtconnect, rrt-smooth, astar, drm, drm-smooth, or none"
                in capsys.readouterr().err)


def test_the_planner_benchmark_default_matches_its_rows():
    from benchmarks.cli import PLANNER_BASELINES
    from benchmarks.planner import BASELINE_ROWS

    assert ",".join(BASELINE_ROWS) == PLANNER_BASELINES


def test_gen3_runs_the_drm_rows_on_its_shipped_roadmap(tmp_path):
    out = tmp_path / "drm.json"
    assert main(["planner", "--robot", "gen3", "--workspaces", "1", "--queries", "2", "--timeout-ms", "400",
                 "--baselines", "drm,drm-smooth", "--json", str(tmp_path / "summary.json"), "--records", str(out)]) == 0
    report = json.loads(out.read_text())
    assert set(report["records"]) == {"c2g", "c2g-pure-descent", "greedy", "drm", "drm-smooth"}
    assert len(report["drm_build_ms"]["per_workspace"]) == 1 and report["drm_build_ms"]["fcl_rejections"] == 0
    for record in report["records"]["drm"]:
        assert (record["length_rad"] is None) == (not record["success"]) and record["time_ms"] > 0


@pytest.mark.parametrize(("records", "message"), [
    ("same", "is also the --json summary; expected another file"),
    ("dir", "is a directory; expected a JSON file path"),
    ("docs", "is inside docs/; raw per-query records stay out of git"),
])
def test_bad_records_paths_are_refused_before_any_run(tmp_path, capsys, records, message):
    from training.provenance import REPOSITORY_ROOT

    out = tmp_path / "planner.json"
    path = {"same": out, "dir": tmp_path, "docs": REPOSITORY_ROOT / "docs" / "results" / "raw.json"}[records]
    for command in ("planner", "paper"):
        with pytest.raises(SystemExit) as exit_info:
            main([command, "--robot", "planar2", "--json", str(out), "--records", str(path)])
        assert exit_info.value.code == 2 and f"--records: {path} {message}" in capsys.readouterr().err
    assert not out.exists()
