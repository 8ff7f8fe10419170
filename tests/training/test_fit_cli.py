"""``c2g-train fit`` end to end at tiny sizes: run files, exact resume, refusals, bad arguments, real learning."""

import json

import pytest
import torch

from service.model.config import ModelConfig
from training.cli import main
from training.model.checkpoint import load_checkpoint
from training.model.curves import read_rows

torch.set_num_threads(1)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TINY_MODEL = ["--encoder-widths", "16,32", "--hof-widths", "32", "--head-widths", "16,16", "--kernels", "16",
              "--tuples-per-pool", "512", "--workspaces-per-step", "2", "--tuples-per-workspace", "64", "--no-progress"]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    out = tmp_path_factory.mktemp("fit") / "data"
    assert main(["dataset", "--robot", "planar2", "--workspaces", "4", "--goals", "3", "--grid", "16", "--out",
                 str(out), "--no-progress"]) == 0
    return out


def _fit(data, run, *extra):
    return main(["fit", "--data", str(data), "--out", str(run), *TINY_MODEL, *extra])


def test_fit_writes_the_run_directory(data, tmp_path, capsys):
    run = tmp_path / "run"
    assert _fit(data, run, "--steps", "20", "--eval-every", "10") == 0
    out = capsys.readouterr().out
    assert "trained 20 steps in" in out and "held-out RMSE" in out and "relative" in out
    assert {p.name for p in run.iterdir()} == {"checkpoint.pt", "loss.csv", "loss.png", "metrics.json",
                                               "model_config.json", "split.json"}
    assert [r[0] for r in read_rows(run)] == [0, 10, 20]
    assert (run / "loss.png").read_bytes()[:8] == PNG_MAGIC
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["steps"] == 20 and metrics["train_workspaces"] == 3 and metrics["heldout_workspaces"] == 1
    assert metrics["heldout_tuples"] == 512 and metrics["tuples_per_step"] == 128
    assert metrics["heldout_rmse_rad"] == pytest.approx(read_rows(run)[-1][2])
    assert metrics["heldout_relative_rmse"] == pytest.approx(metrics["heldout_rmse_rad"]
                                                             / metrics["heldout_mean_cost_rad"])
    split = json.loads((run / "split.json").read_text())
    assert len(split["heldout_workspace_indices"]) == 1 and len(split["heldout_scene_seeds"]) == 1
    assert sorted(split["train_positions"] + split["heldout_positions"]) == [0, 1, 2, 3]
    checkpoint = load_checkpoint(run)
    assert checkpoint["step"] == 20 and checkpoint["model_config"]["kernels"] == 16
    assert json.loads(checkpoint["dataset_spec"])["robot"] == "planar2"
    assert float(checkpoint["model_state"]["head.cost_scale"]) == pytest.approx(metrics["cost_scale_rad"])
    stored = ModelConfig.from_dict(checkpoint["model_config"])
    assert ModelConfig.from_dict(json.loads((run / "model_config.json").read_text())) == stored


def test_resume_continues_exactly(data, tmp_path):
    whole, halves = tmp_path / "whole", tmp_path / "halves"
    assert _fit(data, whole, "--steps", "16", "--eval-every", "4", "--checkpoint-every", "3") == 0
    assert _fit(data, halves, "--steps", "8", "--eval-every", "4") == 0
    assert _fit(data, halves, "--steps", "16", "--eval-every", "4", "--resume") == 0
    a, b = load_checkpoint(whole), load_checkpoint(halves)
    assert a["step"] == b["step"] == 16
    for name, tensor in a["model_state"].items():
        torch.testing.assert_close(b["model_state"][name], tensor, atol=1e-6, rtol=0, msg=name)
    flat = [[value for row in read_rows(run) for value in row] for run in (halves, whole)]
    assert flat[0] == pytest.approx(flat[1], rel=1e-6, nan_ok=True)
    assert json.loads((halves / "metrics.json").read_text())["heldout_rmse_rad"] == pytest.approx(
        json.loads((whole / "metrics.json").read_text())["heldout_rmse_rad"], abs=1e-6)


def test_existing_run_needs_resume_and_keeps_its_settings(data, tmp_path, capsys):
    run = tmp_path / "run"
    assert _fit(data, run, "--steps", "2") == 0
    before = (run / "checkpoint.pt").read_bytes()
    capsys.readouterr()
    assert _fit(data, run, "--steps", "4") == 2
    err = capsys.readouterr().err
    assert "already holds a run" in err and "pass --resume" in err
    assert _fit(data, run, "--steps", "4", "--resume", "--lr", "0.01") == 2
    err = capsys.readouterr().err
    assert "--lr 0.01 (run: 0.0003)" in err and "new run directory" in err
    other = tmp_path / "other"
    assert main(["dataset", "--robot", "planar2", "--workspaces", "4", "--goals", "3", "--grid", "16", "--seed", "1",
                 "--out", str(other), "--no-progress"]) == 0
    capsys.readouterr()
    assert _fit(other, run, "--steps", "4", "--resume") == 2
    assert "is not the dataset" in capsys.readouterr().err
    assert (run / "checkpoint.pt").read_bytes() == before


@pytest.mark.parametrize(("args", "message"), [
    (["--data", "{tmp}/missing", "--out", "{tmp}/run", "--steps", "2"], "is not a directory"),
    (["--data", "{data}", "--out", "{tmp}/run", "--steps", "0"], "--steps must be at least 1"),
    (["--data", "{data}", "--out", "{tmp}/run", "--epochs", "0"], "--epochs must be at least 1"),
    (["--data", "{data}", "--out", "{tmp}/run", "--resume"], "holds no checkpoint.pt"),
    (["--data", "{data}", "--out", "{tmp}/run", "--tuples-per-workspace", "0"], "at least 1"),
    (["--data", "{tmp}", "--out", "{tmp}/run", "--steps", "2"], "holds no dataset.json"),
])
def test_bad_arguments_exit_2_with_a_message(data, tmp_path, capsys, args, message):
    argv = [a.format(tmp=tmp_path, data=data) for a in args]
    assert main(["fit", *argv, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("c2g-train fit: error:") and message in err


def test_training_reduces_heldout_error(tmp_path):
    data = tmp_path / "data"
    assert main(["dataset", "--robot", "planar2", "--workspaces", "6", "--goals", "32", "--grid", "16", "--out",
                 str(data), "--no-progress"]) == 0
    run = tmp_path / "run"
    assert main(["fit", "--data", str(data), "--out", str(run), "--steps", "200", "--eval-every", "50", "--lr", "1e-3",
                 *TINY_MODEL, "--tuples-per-pool", "1024", "--workspaces-per-step", "4",
                 "--tuples-per-workspace", "128"]) == 0
    rows = read_rows(run)
    assert rows[-1][2] < 0.8 * rows[0][2], rows
    assert rows[-1][1] < rows[1][1], rows  # the training loss fell too


def _goal_self_cost(run, data):
    """Mean predicted f(g, g) (rad) over every goal of every workspace, and the mean finite label."""
    from training.dataset.reader import LabelDataset
    from training.model.checkpoint import load_model

    model, _ = load_model(run)
    values, labels = [], []
    with torch.no_grad():
        for sample in LabelDataset(data):
            goals = torch.from_numpy(sample.configurations[sample.goal_indices][None].astype("float32"))
            points = torch.from_numpy(sample.points_m[None].astype("float32"))
            values.append(model(points, goals, goals).mean().item())
            labels.append(float(sample.costs[torch.isfinite(torch.from_numpy(sample.costs)).numpy()].mean()))
    return sum(values) / len(values), sum(labels) / len(labels)


def test_goal_tuples_teach_zero_cost_at_the_goal(tmp_path):
    data = tmp_path / "data"
    assert main(["dataset", "--robot", "planar2", "--workspaces", "4", "--goals", "16", "--grid", "16", "--out",
                 str(data), "--no-progress"]) == 0
    common = ["--steps", "600", "--lr", "3e-3", *TINY_MODEL]
    assert main(["fit", "--data", str(data), "--out", str(tmp_path / "without"), *common,
                 "--goal-tuples-per-workspace", "0"]) == 0
    assert main(["fit", "--data", str(data), "--out", str(tmp_path / "with"), *common,
                 "--goal-tuples-per-workspace", "24"]) == 0
    without, mean_label = _goal_self_cost(tmp_path / "without", data)
    with_goals, _ = _goal_self_cost(tmp_path / "with", data)
    assert with_goals < 0.5 * without, (with_goals, without)
    assert with_goals < 0.15 * mean_label, (with_goals, mean_label)


def test_init_from_starts_where_the_source_run_ended(data, tmp_path):
    source, tuned = tmp_path / "source", tmp_path / "tuned"
    assert _fit(data, source, "--steps", "20") == 0
    assert _fit(data, tuned, "--steps", "10", "--init-from", str(source)) == 0
    assert read_rows(tuned)[0][2] == pytest.approx(read_rows(source)[-1][2], rel=1e-6)
    assert json.loads((tuned / "metrics.json").read_text())["init_from"] == source.name  # outside the repository
    assert load_checkpoint(tuned)["step"] == 10


@pytest.mark.parametrize(("extra", "message"), [
    (["--kernels", "8"], "trained a different model"),
    (["--seed", "5"], "other held-out workspaces"),
    (["--resume"], "cannot be combined with --resume"),
])
def test_init_from_refuses_what_would_not_fit_or_would_leak(data, tmp_path, capsys, extra, message):
    source = tmp_path / "source"
    assert _fit(data, source, "--steps", "5") == 0
    capsys.readouterr()
    assert _fit(data, tmp_path / "tuned", "--steps", "5", "--init-from", str(source), *extra) == 2
    assert message in capsys.readouterr().err


def test_init_from_a_directory_without_a_run_is_refused(data, tmp_path, capsys):
    assert _fit(data, tmp_path / "tuned", "--steps", "5", "--init-from", str(tmp_path)) == 2
    assert "holds no checkpoint.pt" in capsys.readouterr().err


def test_a_fine_tuned_model_remembers_every_dataset_its_weights_saw(data, tmp_path):
    """--init-from records the source run's dataset (and its own sources); export carries them, so the
    benchmarks refuse the base run's training scenes too."""
    from benchmarks.planner import training_scene_seeds
    from training.dataset.reader import LabelDataset
    from training.dataset.spec import workspace_seeds
    from training.export import export_run

    other = tmp_path / "other-data"
    assert main(["dataset", "--robot", "planar2", "--workspaces", "3", "--goals", "3", "--grid", "16", "--seed", "9",
                 "--out", str(other), "--no-progress"]) == 0
    source, tuned, again = tmp_path / "source", tmp_path / "tuned", tmp_path / "again"
    assert _fit(data, source, "--steps", "5") == 0
    assert _fit(other, tuned, "--steps", "5", "--init-from", str(source)) == 0
    assert _fit(other, again, "--steps", "5", "--init-from", str(tuned)) == 0
    base_spec, other_spec = LabelDataset(data).spec, LabelDataset(other).spec
    assert load_checkpoint(source).get("base_dataset_specs") == []
    assert load_checkpoint(tuned)["base_dataset_specs"] == [base_spec.to_json()]
    assert load_checkpoint(again)["base_dataset_specs"] == [other_spec.to_json(), base_spec.to_json()]
    model = tmp_path / "model"
    manifest = json.loads(export_run(tuned, model).read_text())
    assert [s["seed"] for s in manifest["training"]["base_dataset_specs"]] == [0]
    seeds = training_scene_seeds(model)
    for spec in (base_spec, other_spec):
        assert {workspace_seeds(spec, i)[0] for i in range(spec.workspaces)} <= seeds
    assert len(seeds) == base_spec.workspaces + other_spec.workspaces


def _slope_error(run, data):
    """Mean (slope - 1)² of a run's model over its training tuples' shortest-path steps."""
    import numpy as np

    from service.robots import load_robot
    from training.dataset.reader import LabelDataset
    from training.model.checkpoint import load_model
    from training.model.data import build_pools
    from training.model.successors import GridSuccessors

    model, _ = load_model(run)
    pool = build_pools(LabelDataset(data), {"train": range(4)}, 256, 1, 0, GridSuccessors(load_robot("planar2"),
                                                                                          16))["train"]
    with torch.no_grad():
        tensors = [torch.from_numpy(a) for a in (pool.points, pool.q, pool.g, pool.successor)]
        value, ahead = model(*tensors[:3]).numpy(), model(tensors[0], tensors[3], tensors[2]).numpy()
    has = pool.step > 0
    return float(np.mean(((value - ahead)[has] / pool.step[has] - 1.0) ** 2))


def test_the_direction_loss_teaches_the_slope_along_shortest_paths(data, tmp_path):
    values, both = tmp_path / "values", tmp_path / "both"
    assert _fit(data, values, "--steps", "150", "--lr", "3e-3") == 0
    assert _fit(data, both, "--steps", "150", "--lr", "3e-3", "--direction-weight", "1") == 0
    assert load_checkpoint(both)["options"]["direction_weight"] == 1.0
    assert load_checkpoint(values)["options"]["direction_weight"] == 0.0
    with_loss, without = _slope_error(both, data), _slope_error(values, data)
    assert with_loss < 0.8 * without, (with_loss, without)  # seeded: 0.28 vs 0.40 here


def test_the_direction_loss_trains_on_roadmap_labels_and_is_refused_when_negative(data, tmp_path, capsys):
    roadmap = tmp_path / "roadmap"
    assert main(["dataset", "--robot", "gen3", "--workspaces", "2", "--goals", "2", "--prm-vertices", "60", "--out",
                 str(roadmap), "--no-progress"]) == 0
    assert _fit(roadmap, tmp_path / "r", "--steps", "2", "--direction-weight", "1") == 0
    assert load_checkpoint(tmp_path / "r")["options"]["direction_weight"] == 1.0
    capsys.readouterr()
    assert _fit(data, tmp_path / "n", "--steps", "2", "--direction-weight", "-1") == 2
    assert "--direction-weight must be >= 0" in capsys.readouterr().err


def test_runs_from_before_a_dataset_field_existed_resume_and_fine_tune_as_before(data, tmp_path, capsys):
    from training.model.checkpoint import save_checkpoint

    run = tmp_path / "old"
    assert _fit(data, run, "--steps", "5") == 0
    payload = load_checkpoint(run)
    spec = json.loads(payload["dataset_spec"])
    del spec["region_goals"]  # as written before --region-goals existed
    save_checkpoint(run, {**payload, "dataset_spec": json.dumps(spec, sort_keys=True)})
    assert main(["fit", "--data", str(data), "--out", str(run), "--steps", "8", "--resume", "--no-progress"]) == 0
    assert load_checkpoint(run)["step"] == 8
    payload = load_checkpoint(run)
    save_checkpoint(run, {**payload, "dataset_spec": json.dumps(spec, sort_keys=True)})
    capsys.readouterr()
    # the same dataset: the held-out check still applies to the old run's split
    assert _fit(data, tmp_path / "tuned", "--steps", "5", "--init-from", str(run), "--seed", "5") == 2
    assert "other held-out workspaces" in capsys.readouterr().err


def test_export_refuses_a_checkpoint_short_of_its_fit_unless_partial(data, tmp_path, capsys, monkeypatch):
    """A fit stopped after its step-4 checkpoint of 8: export refuses it (it would silently ship an earlier
    model), --partial exports it without the metrics of another step; once resumed to 8 it exports."""
    import training.fit
    from service.model.manifest import load_manifest

    saved = training.fit.save_checkpoint

    def save_then_stop(run_dir, payload):
        saved(run_dir, payload)
        if payload["step"] == 4:
            raise KeyboardInterrupt

    monkeypatch.setattr(training.fit, "save_checkpoint", save_then_stop)
    run, model = tmp_path / "run", tmp_path / "model"
    assert _fit(data, run, "--steps", "8", "--checkpoint-every", "4", "--eval-every", "4") != 0
    monkeypatch.setattr(training.fit, "save_checkpoint", saved)
    assert load_checkpoint(run)["target_steps"] == 8 and not (run / "metrics.json").exists()
    capsys.readouterr()
    assert main(["export", str(run), "--out", str(model)]) == 2
    err = capsys.readouterr().err
    assert "checkpoint is from step 4 of the 8" in err and "--partial" in err and not model.exists()
    assert main(["export", str(run), "--out", str(model), "--partial"]) == 0
    manifest = load_manifest(model)
    assert manifest.training["checkpoint"]["step"] == 4 and manifest.training["metrics"] is None
    assert _fit(data, run, "--steps", "8", "--resume") == 0
    assert main(["export", str(run), "--out", str(model)]) == 0
    manifest = load_manifest(model)
    assert manifest.training["checkpoint"]["step"] == 8 and manifest.training["metrics"]["steps"] == 8
    assert manifest.held_out_metrics["heldout_rmse_rad"] == manifest.training["metrics"]["heldout_rmse_rad"]
