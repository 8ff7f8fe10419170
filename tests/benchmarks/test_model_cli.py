"""Smoke run of ``c2g-bench model`` on a random gen3 model: the command works and its JSON is complete."""

import json

from benchmarks.cli import main


def test_model_benchmark_writes_targets_and_timings(tmp_path, capsys):
    out = tmp_path / "model.json"
    assert main(["model", "--repeats", "5", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["robot"] == "gen3" and report["kernels"] == 128
    for name, check in report["targets"].items():
        assert check["median_ms"] > 0, name
    assert "wrote" in capsys.readouterr().out
