"""Smoke run of ``c2g-bench foundation``: the command works and its JSON is complete."""

import json

from benchmarks.cli import main


def test_foundation_benchmark_writes_complete_json(tmp_path, capsys):
    out = tmp_path / "foundation.json"
    status = main(["foundation", "--robots", "planar2,gen3", "--workspaces", "1", "--configs", "300",
                   "--json", str(out)])
    assert status == 0
    results = json.loads(out.read_text())
    assert set(results["robots"]) == {"planar2", "gen3"}
    for entry in results["robots"].values():
        for key in ("fk_configs_per_s", "fast_checker_configs_per_s", "fcl_configs_per_s", "fast_over_fcl"):
            assert entry[key] > 0
        for model in ("primitives", "points"):
            agreement = entry["agreement"][model]
            assert agreement["fcl_free"] + agreement["fcl_colliding"] == 300
            assert agreement["fast_false_free"] == 0
    assert set(results["gen3_targets"]) == {"fast_checker_configs_per_s", "fcl_configs_per_s"}
    printed = capsys.readouterr().out
    assert "fast/FCL" in printed and "wrote" in printed
