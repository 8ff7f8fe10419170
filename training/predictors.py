"""What ``c2g-train evaluate`` evaluates: a RUN (torch checkpoint) or an exported MODEL (ONNX Runtime).

Both give the robot, the dataset spec trained on, the held-out workspaces ({index: scene seed}), and
predicted costs (rad) for all stored (configuration, goal) pairs or for sampled tuples.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from training.dataset.reader import WorkspaceSample
from training.dataset.spec import DatasetSpec
from training.model.errors import TrainingError

MANIFEST_NAME = "manifest.json"


@dataclass(frozen=True)
class Predictor:
    """A trained model as the evaluation sees it. ``step``: training steps (None when unknown)."""

    kind: str
    robot: str
    dataset_spec_json: str | None
    heldout: dict[int, int] | None
    step: int | None
    predict_all: Callable[[WorkspaceSample], np.ndarray]
    predict_tuples: Callable[[WorkspaceSample, np.ndarray, np.ndarray], np.ndarray]

    def trained_on(self, spec: DatasetSpec) -> bool:
        return self.dataset_spec_json is not None and _canonical(self.dataset_spec_json) == spec.to_json()


def _canonical(spec) -> str:
    text = spec if isinstance(spec, str) else json.dumps(spec)
    return DatasetSpec.from_json(text).to_json()


def load_predictor(path: Path, device: str = "cpu") -> Predictor:
    """A RUN directory (checkpoint.pt) or a MODEL directory (manifest.json)."""
    path = Path(path)
    if (path / MANIFEST_NAME).exists():
        return _model_predictor(path)
    if (path / "checkpoint.pt").exists():
        return _run_predictor(path, device)
    raise TrainingError(f"{path} holds neither checkpoint.pt (a `c2g-train fit` run) nor {MANIFEST_NAME} "
                        "(a `c2g-train export` model)")


def _run_predictor(run_dir: Path, device: str) -> Predictor:
    import torch  # here, not at the top: a predictor of an exported model needs no torch

    from training.model.checkpoint import load_model
    from training.model.data import Split
    from training.model.predict import predict_costs

    model, checkpoint = load_model(run_dir, device)
    split = Split.read(run_dir)

    def tuples(sample: WorkspaceSample, q: np.ndarray, g: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            points = torch.from_numpy(np.asarray(sample.points_m, np.float32))[None].to(device)
            predicted = model(points, torch.from_numpy(q)[None].to(device), torch.from_numpy(g)[None].to(device))
        return predicted[0].cpu().numpy()

    return Predictor("run", model.config.robot, checkpoint["dataset_spec"],
                     dict(zip(split.heldout_indices, split.heldout_scene_seeds, strict=True)), checkpoint["step"],
                     lambda sample: predict_costs(model, sample, device), tuples)


def _model_predictor(model_dir: Path) -> Predictor:
    from service.model import C2GRuntime, load_manifest

    manifest = load_manifest(model_dir)
    runtime = C2GRuntime.load(model_dir)
    training = manifest.training or {}
    split = training.get("split") or {}
    heldout = (dict(zip(split["heldout_workspace_indices"], split["heldout_scene_seeds"], strict=True))
               if "heldout_workspace_indices" in split else None)
    metrics = training.get("metrics") or {}

    def all_pairs(sample: WorkspaceSample) -> np.ndarray:
        weights = runtime.encode(sample.points_m)
        configurations = np.asarray(sample.configurations, np.float64)
        return np.stack([runtime.cost(weights, configurations, configurations[goal])
                         for goal in sample.goal_indices])

    def tuples(sample: WorkspaceSample, q: np.ndarray, g: np.ndarray) -> np.ndarray:
        return runtime.cost(runtime.encode(sample.points_m), q.astype(np.float64), g.astype(np.float64))

    spec = training.get("dataset_spec")
    return Predictor("model", manifest.robot, None if spec is None else json.dumps(spec) if not isinstance(
        spec, str) else spec, heldout, metrics.get("steps"), all_pairs, tuples)
