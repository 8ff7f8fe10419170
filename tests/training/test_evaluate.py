"""``c2g-train evaluate``: held-out RMSE from a RUN directory, the planar2 figure, other datasets, bad input."""

import json

import numpy as np
import pytest
import torch

from training.cli import main
from training.dataset.reader import LabelDataset
from training.model.checkpoint import load_model
from training.model.predict import predict_costs

torch.set_num_threads(1)
TINY_DATA = ["--robot", "planar2", "--workspaces", "4", "--goals", "3", "--grid", "16", "--no-progress"]
TINY_MODEL = ["--encoder-widths", "16,32", "--hof-widths", "32", "--head-widths", "16,16", "--kernels", "16",
              "--tuples-per-pool", "256", "--workspaces-per-step", "2", "--tuples-per-workspace", "64", "--no-progress"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("evaluate")
    assert main(["dataset", *TINY_DATA, "--out", str(root / "data")]) == 0
    assert main(["fit", "--data", str(root / "data"), "--out", str(root / "run"), "--steps", "10", *TINY_MODEL]) == 0
    return root


def test_evaluate_reports_heldout_rmse_and_draws_the_figure(trained, tmp_path, capsys):
    png = tmp_path / "fig4.png"
    assert main(["evaluate", str(trained / "run"), "--data", str(trained / "data"), "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "evaluated 1 held-out workspaces" in out and "RMSE" in out and "relative RMSE" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = json.loads((trained / "run" / "evaluation.json").read_text())
    split = json.loads((trained / "run" / "split.json").read_text())
    assert report["same_dataset"] and report["workspaces"] == 1
    assert [w["workspace_index"] for w in report["per_workspace"]] == split["heldout_workspace_indices"]
    sample = LabelDataset(trained / "data").read(split["heldout_positions"][0])
    assert report["tuples"] == int(np.isfinite(sample.costs).sum())
    assert report["relative_rmse"] == pytest.approx(report["rmse_rad"] / report["mean_cost_rad"])


def test_grid_prediction_equals_the_model_on_pairs(trained):
    model, _ = load_model(trained / "run")
    sample = LabelDataset(trained / "data").read(0)
    predicted = predict_costs(model, sample)
    assert predicted.shape == sample.costs.shape
    rng = np.random.default_rng(0)
    goals, configs = rng.integers(0, 3, 20), rng.integers(0, len(sample.configurations), 20)
    q = torch.from_numpy(sample.configurations[configs].astype(np.float32))[None]
    g = torch.from_numpy(sample.configurations[sample.goal_indices[goals]].astype(np.float32))[None]
    with torch.no_grad():
        direct = model(torch.from_numpy(sample.points_m)[None], q, g)[0].numpy()
    np.testing.assert_allclose(predicted[goals, configs], direct, rtol=1e-5, atol=1e-5)


def test_another_dataset_is_evaluated_whole(trained, tmp_path, capsys):
    other = tmp_path / "other"
    assert main(["dataset", *TINY_DATA, "--seed", "7", "--out", str(other)]) == 0
    json_path = tmp_path / "eval.json"
    assert main(["evaluate", str(trained / "run"), "--data", str(other), "--json", str(json_path),
                 "--tuples-per-workspace", "100"]) == 0
    out = capsys.readouterr().out
    assert "is not the dataset" in out and "evaluating all its workspaces" in out
    report = json.loads(json_path.read_text())
    assert not report["same_dataset"] and report["workspaces"] == 4 and report["tuples"] == 400


@pytest.mark.parametrize(("argv", "message"), [
    (["{tmp}", "--data", "{data}"], "holds neither checkpoint.pt"),
    (["{run}", "--data", "{tmp}/missing"], "is not a directory"),
    (["{run}", "--data", "{data}", "--png", "{tmp}/x.png", "--goal", "9"], "--goal 9 out of range"),
    (["{run}", "--data", "{data}", "--png", "{tmp}/x.png", "--workspace", "99"], "not among the evaluated"),
])
def test_bad_arguments_exit_2(trained, tmp_path, capsys, argv, message):
    args = [a.format(tmp=tmp_path, run=trained / "run", data=trained / "data") for a in argv]
    assert main(["evaluate", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("c2g-train evaluate: error:") and message in err


def test_an_exported_model_evaluates_like_its_run(trained, tmp_path, capsys):
    """evaluate MODEL goes through the serving runtime and reproduces the run's held-out figures."""
    model_dir = tmp_path / "model"
    assert main(["export", str(trained / "run"), "--out", str(model_dir)]) == 0
    files_before = sorted(p.name for p in model_dir.iterdir())
    run_json, model_json = tmp_path / "run.json", tmp_path / "model.json"
    assert main(["evaluate", str(trained / "run"), "--data", str(trained / "data"), "--json", str(run_json)]) == 0
    assert main(["evaluate", str(model_dir), "--data", str(trained / "data"), "--json", str(model_json)]) == 0
    assert "held-out" in capsys.readouterr().out
    run_report, model_report = json.loads(run_json.read_text()), json.loads(model_json.read_text())
    assert model_report["evaluated"] == "model" and model_report["same_dataset"]
    assert model_report["tuples"] == run_report["tuples"]
    assert model_report["rmse_rad"] == pytest.approx(run_report["rmse_rad"], rel=1e-4)
    assert sorted(p.name for p in model_dir.iterdir()) == files_before  # the model directory is left alone

