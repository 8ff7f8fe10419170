"""A run directory's checkpoint: written atomically, read back into a C2GNet.

``RUN/checkpoint.pt`` (torch.save of a dict, loadable with ``weights_only=True``):
  format_version 1; step (updates done); epoch; model_state (C2GNet.state_dict(): encoder.*, head.hidden1/2,
  head.output, head.cost_scale); optimizer_state (Adam); rng (numpy batch Generator state, torch CPU state);
  model_config (ModelConfig.to_dict()); dataset_spec (DatasetSpec.to_json()); options (resolved training
  settings); running (train-loss accumulator since the last loss.csv row); training_seconds (all runs).
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from service.model.config import ModelConfig
from training.model.errors import TrainingError
from training.model.network import C2GNet

CHECKPOINT_NAME = "checkpoint.pt"
CHECKPOINT_FORMAT = 1


def checkpoint_path(run_dir: Path) -> Path:
    return Path(run_dir) / CHECKPOINT_NAME


def save_checkpoint(run_dir: Path, payload: dict) -> Path:
    """Write ``payload`` to RUN/checkpoint.pt via a temporary file and an atomic rename."""
    path = checkpoint_path(run_dir)
    temporary = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    torch.save({"format_version": CHECKPOINT_FORMAT, **payload}, temporary)
    os.replace(temporary, path)
    return path


def load_checkpoint(run_dir: Path) -> dict:
    """The checkpoint dict of a run directory; TrainingError when there is none or it is unreadable."""
    path = checkpoint_path(run_dir)
    if not path.exists():
        raise TrainingError(f"{run_dir} holds no {CHECKPOINT_NAME}; expected a run directory written by "
                            "`c2g-train fit`")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # a truncated or foreign file: say which
        raise TrainingError(f"{path} is not a readable c2g checkpoint: {error}") from error
    if payload.get("format_version") != CHECKPOINT_FORMAT:
        raise TrainingError(f"{path} has checkpoint format {payload.get('format_version')!r}; expected "
                            f"{CHECKPOINT_FORMAT}")
    return payload


def load_model(run_dir: Path, device: str = "cpu") -> tuple[C2GNet, dict]:
    """(C2GNet in eval mode with the checkpoint's weights, checkpoint dict) of a run directory."""
    payload = load_checkpoint(run_dir)
    model = C2GNet(ModelConfig.from_dict(payload["model_config"]))
    model.load_state_dict(payload["model_state"])
    return model.to(device).eval(), payload
