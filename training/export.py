"""Export a trained run to a serving model directory: encoder.onnx, head.npz and manifest.json.

``export_run(RUN, OUT)`` rebuilds the C2GNet from RUN/checkpoint.pt, exports its encoder to ONNX
(points (1, N, point_dim) float32 m with dynamic N -> centres, inverse_widths (1, K, input_dim)), checks
it with onnx.checker and against torch in ONNX Runtime, writes the shared head as numpy arrays and
finally the manifest (see service.model.manifest). Files are written via temporary names and renamed,
manifest last, so a reader never sees a half-written model.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np
import onnx
import torch

from service import __version__
from service.model.config import ModelConfig
from service.model.errors import ModelLoadError
from service.model.manifest import ENCODER_FILE, HEAD_FILE, read_manifest_robot, write_manifest
from service.robots import robot_folder
from service.robots.registry import ROBOT_SCENES, ROBOT_SETTINGS, ROBOT_URDF
from service.versions import package_versions
from training.model.checkpoint import load_model
from training.model.errors import TrainingError
from training.provenance import recorded_path, recorded_paths

ONNX_OPSET = 17
METRICS_NAME = "metrics.json"
SPLIT_NAME = "split.json"
EVALUATION_NAME = "evaluation.json"
EVALUATION_SUMMARY_KEYS = ("same_dataset", "workspaces", "tuples", "rmse_rad", "relative_rmse", "mean_cost_rad", "step",
                           "labels")
CHECK_POINTS = 300  # rows of the random cloud that export_run runs through torch and ONNX Runtime
CHECK_RTOL, CHECK_ATOL = 1e-4, 1e-5


class ExportError(TrainingError):
    """A run that cannot be exported, or an output directory that must not be overwritten."""


def export_run(run_dir: Path, out_dir: Path, partial: bool = False) -> Path:
    """Export RUN (checkpoint.pt; metrics.json, split.json, evaluation.json if present) into ``out_dir``
    -> the manifest path.

    Refuses an ``out_dir`` whose manifest belongs to another robot (or cannot be read), and a checkpoint short
    of its fit's --steps (a fit still running, or stopped) unless ``partial``; metrics.json of another step
    than the checkpoint's is left out of the manifest.
    """
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    model, checkpoint = load_model(run_dir)
    config = model.config
    _check_finished(run_dir, checkpoint, partial)
    _check_out_dir(out_dir, config.robot)
    out_dir.mkdir(parents=True, exist_ok=True)
    _atomic(out_dir / ENCODER_FILE, lambda path: export_encoder(model.encoder, config, path))
    check_encoder(model.encoder, config, out_dir / ENCODER_FILE)
    _atomic(out_dir / HEAD_FILE, lambda path: _save_npz(path, head_arrays(model.head)))
    copy_robot_files(config.robot, out_dir)
    metrics = _read_optional_json(run_dir / METRICS_NAME)
    if metrics is not None and metrics.get("steps") not in (None, checkpoint.get("step")):
        metrics = None  # written when the run ended at another step: not this checkpoint's figures
    evaluation = _read_optional_json(run_dir / EVALUATION_NAME)
    metrics, evaluation = recorded_paths(metrics), recorded_paths(evaluation)  # runs written before the rule
    training = {"run_dir": recorded_path(run_dir), "dataset_spec": _dataset_spec(checkpoint),
                "base_dataset_specs": [_dataset_spec({"dataset_spec": spec})
                                       for spec in checkpoint.get("base_dataset_specs", [])],
                "metrics": metrics, "split": _read_optional_json(run_dir / SPLIT_NAME), "evaluation": evaluation,
                "checkpoint": recorded_paths(_checkpoint_summary(checkpoint))}
    return write_manifest(out_dir, config, training=training,
                          held_out_metrics=held_out_metrics(metrics, evaluation), package_versions=export_versions())


def export_encoder(encoder: torch.nn.Module, config: ModelConfig, path: Path) -> None:
    """torch.onnx.export (TorchScript exporter, works offline) of points -> (centres, inverse_widths)."""
    example = torch.zeros(1, 16, config.point_dim, dtype=torch.float32)
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")  # the TorchScript exporter is deprecated in favour of dynamo
        torch.onnx.export(encoder.eval(), (example,), str(path), input_names=["points"],
                          output_names=["centres", "inverse_widths"], dynamic_axes={"points": {1: "N"}},
                          opset_version=ONNX_OPSET, dynamo=False)
    onnx.checker.check_model(onnx.load(str(path)), full_check=True)


def check_encoder(encoder: torch.nn.Module, config: ModelConfig, path: Path) -> None:
    """Run a seeded random cloud through torch and ONNX Runtime; ExportError unless they agree (rtol 1e-4)."""
    import onnxruntime as ort

    points = np.random.default_rng(0).uniform(-1.0, 1.0, (1, CHECK_POINTS, config.point_dim)).astype(np.float32)
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    session = ort.InferenceSession(str(path), sess_options=options, providers=["CPUExecutionProvider"])
    exported = session.run(["centres", "inverse_widths"], {"points": points})
    with torch.no_grad():
        reference = [t.numpy() for t in encoder.eval()(torch.from_numpy(points))]
    for name, got, want in zip(("centres", "inverse_widths"), exported, reference, strict=True):
        if got.shape != want.shape or not np.allclose(got, want, rtol=CHECK_RTOL, atol=CHECK_ATOL):
            raise ExportError(f"{path}: ONNX Runtime {name} {got.shape} differ from torch {want.shape} "
                              f"(max abs difference {np.abs(got - want).max() if got.shape == want.shape else '-'})")


def head_arrays(head: torch.nn.Module) -> dict[str, np.ndarray]:
    """The CostHead as float32 arrays: W1 (K, H1), b1, W2 (H1, H2), b2, w3 (H2,), b3 (), cost_scale ()."""
    def array(tensor: torch.Tensor) -> np.ndarray:
        return tensor.detach().cpu().to(torch.float32).numpy()

    return {"W1": array(head.hidden1.weight).T.copy(), "b1": array(head.hidden1.bias),
            "W2": array(head.hidden2.weight).T.copy(), "b2": array(head.hidden2.bias),
            "w3": array(head.output.weight).reshape(-1), "b3": array(head.output.bias).reshape(()),
            "cost_scale": array(head.cost_scale).reshape(())}


def held_out_metrics(metrics: dict | None, evaluation: dict | None = None) -> dict:
    """Held-out figures: the "heldout*" entries of RUN/metrics.json (fit), and under "evaluation" the summary of
    RUN/evaluation.json (`c2g-train evaluate`; same_dataset false means another dataset's workspaces)."""
    result = {k: v for k, v in (metrics or {}).items() if k.startswith(("heldout", "held_out"))}
    if isinstance(evaluation, dict):
        result["evaluation"] = {k: evaluation[k] for k in EVALUATION_SUMMARY_KEYS if k in evaluation}
    return result


def export_versions() -> dict[str, str]:
    """Versions of the packages that produced (and will read) the export."""
    return {"c2g": __version__, **package_versions(("torch", "onnx", "onnxruntime", "numpy"), missing="absent")}


def copy_robot_files(robot: str, out_dir: Path) -> None:
    """Put the robot's definition (robot.urdf, robot.json, scenes.json) beside the model, so that the model folder
    is a complete robot folder of a model store; nothing to do when ``out_dir`` is that folder already."""
    folder = robot_folder(robot)
    if folder.resolve() == out_dir.resolve():
        return
    for name in (ROBOT_URDF, ROBOT_SETTINGS, ROBOT_SCENES):
        if (folder / name).is_file():
            _atomic(out_dir / name, lambda path, source=folder / name: shutil.copyfile(source, path))


def _check_out_dir(out_dir: Path, robot: str) -> None:
    try:
        existing = read_manifest_robot(out_dir)
    except ModelLoadError as error:
        raise ExportError(f"refusing to overwrite {out_dir}: {error}; remove it or choose another directory") from None
    if existing is not None and existing != robot:
        raise ExportError(f"refusing to overwrite {out_dir}: it holds a model for robot {existing!r}, this run is "
                          f"for {robot!r}; choose another directory (e.g. model_store/{robot})")


def _check_finished(run_dir: Path, checkpoint: dict, partial: bool) -> None:
    """ExportError when the checkpoint is short of its fit's target steps (checkpoints before target_steps
    was recorded pass)."""
    step, target = checkpoint.get("step"), checkpoint.get("target_steps")
    if target is not None and step < target and not partial:
        raise ExportError(f"{run_dir}'s checkpoint is from step {step} of the {target} its fit was asked for: the "
                          "fit is still running or was stopped. Wait until it prints 'trained N steps', resume it "
                          "(c2g-train fit --resume), or pass --partial to export this checkpoint as it is")


def _checkpoint_summary(checkpoint: dict) -> dict:
    """The checkpoint's JSON-serialisable bookkeeping (step, epoch, options, ...), without weights or states."""
    summary = {}
    for key, value in checkpoint.items():
        if key in ("dataset_spec", "base_dataset_specs", "model_config", "rng", "running") or key.endswith("_state"):
            continue
        try:
            json.dumps(value)
        except (TypeError, ValueError):
            continue
        summary[key] = value
    return summary


def _dataset_spec(checkpoint: dict):
    spec = checkpoint.get("dataset_spec")
    if isinstance(spec, str):
        try:
            return json.loads(spec)
        except json.JSONDecodeError:
            return spec
    return spec


def _read_optional_json(path: Path):
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ExportError(f"{path}: not valid JSON ({error})") from None


def _save_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)


def _atomic(target: Path, write) -> Path:
    """Call write(temporary path) beside ``target``, then rename it onto ``target``."""
    handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}-")
    os.close(handle)
    try:
        write(Path(temporary))
        os.chmod(temporary, 0o644)  # mkstemp makes 0600; the service may run as another user (Docker)
        os.replace(temporary, target)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)
    return target
