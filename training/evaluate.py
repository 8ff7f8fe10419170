"""``c2g-train evaluate``: held-out accuracy of a trained run, and the paper's Fig. 4 (prediction, truth, error).

Evaluates a RUN directory (the torch checkpoint) or an exported MODEL directory (manifest.json, through the
serving runtime) against the labels of a dataset: the held-out workspaces (split.json, or the manifest's
copy) when it is the dataset the model was trained on, otherwise all of its workspaces.
Errors are over finite labels only (cost in rad); relative RMSE = RMSE / mean finite label.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from training.dataset.reader import LabelDataset, WorkspaceSample
from training.model.data import draw_tuples
from training.model.errors import TrainingError
from training.predictors import load_predictor
from training.provenance import recorded_path

EVALUATION_NAME = "evaluation.json"


@dataclass(frozen=True)
class EvaluateOptions:
    """An evaluation. workspace: dataset workspace index to plot (default: the first evaluated one)."""

    run_dir: Path
    data_dir: Path
    json_path: Path | None = None  # default RUN/evaluation.json
    png: Path | None = None
    workspace: int | None = None
    goal: int = 0
    tuples_per_workspace: int | None = None  # None: every finite (configuration, goal) label
    seed: int = 0  # for tuples_per_workspace sampling
    device: str = "cpu"


@dataclass(frozen=True)
class EvaluationResult:
    report: dict
    note: str

    def line(self) -> str:
        r = self.report
        which = "held-out" if r["same_dataset"] else "(all)"
        return (f"{self.note}evaluated {r['workspaces']} {which} workspaces ({r['tuples']:,} finite labels) of "
                f"{r['data_dir']}: RMSE {r['rmse_rad']:.4f} rad, relative RMSE {r['relative_rmse']:.4f} "
                f"(mean cost {r['mean_cost_rad']:.3f} rad)")


def _sampled_errors(predictor, sample: WorkspaceSample, count: int, seed: int):
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(sample.index,)))
    q, g, cost = draw_tuples(sample, count, rng)
    return predictor.predict_tuples(sample, q, g) - cost, cost


def evaluate(options: EvaluateOptions) -> EvaluationResult:
    """RMSE over the evaluated workspaces, written to JSON; the figure when ``options.png`` is given."""
    if not Path(options.data_dir).is_dir():
        raise TrainingError(f"--data {options.data_dir} is not a directory; expected a dataset written by "
                            "`c2g-train dataset`")
    if options.tuples_per_workspace is not None and options.tuples_per_workspace < 1:
        raise TrainingError(f"--tuples-per-workspace must be at least 1; got {options.tuples_per_workspace}")
    predictor = load_predictor(options.run_dir, options.device)
    dataset = LabelDataset(options.data_dir)
    if dataset.spec.robot != predictor.robot:
        raise TrainingError(f"{options.run_dir} is a {predictor.robot} model; --data {options.data_dir} holds "
                            f"{dataset.spec.robot} workspaces")
    same = predictor.trained_on(dataset.spec) and predictor.heldout is not None
    note = ""
    if same:
        wanted = predictor.heldout
    else:
        wanted = None
        note = (f"{options.data_dir} is not the dataset {options.run_dir} was trained on; evaluating all its "
                "workspaces\n")
    per_workspace, squared, total, cost_sum = [], 0.0, 0, 0.0
    plotted = None
    for sample in dataset:
        if wanted is not None and sample.index not in wanted:
            continue
        if wanted is not None and wanted[sample.index] != sample.scene_seed:
            raise TrainingError(f"workspace {sample.index} has scene seed {sample.scene_seed}, not the run's "
                                f"{wanted[sample.index]}; the dataset changed since training")
        if options.tuples_per_workspace is None:
            predicted = predictor.predict_all(sample)
            finite = np.isfinite(sample.costs)
            error, labels = (predicted - sample.costs)[finite], sample.costs[finite]
        else:
            error, labels = _sampled_errors(predictor, sample, options.tuples_per_workspace, options.seed)
            predicted = None
        squared += float(np.square(error, dtype=np.float64).sum())
        total += error.size
        cost_sum += float(labels.sum(dtype=np.float64))
        per_workspace.append({"workspace_index": sample.index, "scene_seed": sample.scene_seed, "tuples": error.size,
                              "rmse_rad": float(np.sqrt(np.mean(np.square(error, dtype=np.float64)))),
                              "mean_cost_rad": float(labels.mean(dtype=np.float64))})
        if options.png is not None and plotted is None and options.workspace in (None, sample.index):
            plotted = (sample, predicted if predicted is not None else predictor.predict_all(sample))
    if total == 0:
        raise TrainingError(f"no finite labels to evaluate in {options.data_dir}")
    rmse, mean_cost = math.sqrt(squared / total), cost_sum / total
    report = {"run_dir": recorded_path(options.run_dir), "data_dir": recorded_path(options.data_dir),
              "same_dataset": same, "robot": dataset.spec.robot, "workspaces": len(per_workspace), "tuples": total,
              "rmse_rad": rmse, "relative_rmse": rmse / mean_cost, "mean_cost_rad": mean_cost, "step": predictor.step,
              "evaluated": predictor.kind,
              "labels": "all finite" if options.tuples_per_workspace is None
              else f"{options.tuples_per_workspace} sampled per workspace", "per_workspace": per_workspace}
    json_path = options.json_path or (Path(options.run_dir) / EVALUATION_NAME if predictor.kind == "run" else None)
    if json_path is not None:  # an exported model directory is left as its manifest lists it
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(report, indent=1))
    if options.png is not None:
        if plotted is None:
            raise TrainingError(f"--workspace {options.workspace} is not among the evaluated workspaces "
                                f"{[w['workspace_index'] for w in per_workspace]}")
        plot_prediction(dataset, *plotted, options.goal, options.png, heldout=same)
    return EvaluationResult(report, note)


def plot_prediction(dataset: LabelDataset, sample: WorkspaceSample, predicted: np.ndarray, goal: int, path: Path,
                    heldout: bool = True) -> None:
    """PNG: prediction, ground truth (blank where inf) and |error| over C-space for one goal (grid robots)."""
    if dataset.spec.grid_cells is None:
        raise TrainingError(f"--png needs a grid dataset (planar2, arm3); {dataset.spec.robot} is labelled on a "
                            "roadmap")
    if not 0 <= goal < len(sample.goal_indices):
        raise TrainingError(f"--goal {goal} out of range; the workspace has {len(sample.goal_indices)} goals")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid_shape = (dataset.spec.grid_cells,) * sample.configurations.shape[1]
    truth = np.where(np.isfinite(sample.costs[goal]), sample.costs[goal], np.nan).reshape(grid_shape)
    guess = predicted[goal].reshape(grid_shape)
    q = sample.configurations.reshape(*grid_shape, -1)
    goal_q = sample.configurations[sample.goal_indices[goal]]
    sliced = ""
    if len(grid_shape) == 3:  # slice through the goal's first joint value
        cell = np.unravel_index(sample.goal_indices[goal], grid_shape)[0]
        truth, guess, q, sliced = truth[cell], guess[cell], q[cell], f", slice q0 = {goal_q[0]:.2f} rad"
    extent = [q[0, 0, -1], q[0, -1, -1], q[0, 0, -2], q[-1, 0, -2]]
    top = float(np.nanmax([np.nanmax(truth), guess.max()]))
    figure, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    panels = (("prediction", guess, "magma", top), ("ground truth (blank: collision or unreachable)", truth, "magma",
                                                   top), ("absolute error", np.abs(guess - truth), "viridis", None))
    for ax, (title, image, cmap, vmax) in zip(axes, panels, strict=True):
        shown = ax.imshow(image, origin="lower", extent=extent, aspect="auto", cmap=cmap, vmin=0, vmax=vmax)
        ax.plot(goal_q[-1], goal_q[-2], "c*", markersize=14)
        ax.set_title(title)
        ax.set_xlabel("last joint (rad)")
        ax.set_ylabel("previous joint (rad)")
        figure.colorbar(shown, ax=ax, label="rad")
    kind = "held-out" if heldout else "evaluated"
    figure.suptitle(f"{dataset.spec.robot}: {kind} workspace {sample.index} (seed {sample.scene_seed}), goal {goal}"
                    f"{sliced}")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
