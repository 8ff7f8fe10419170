"""The models the service serves: every ``<store>/<robot>/manifest.json``, verified (sha256s) at start-up.

A robot without a model folder is served without one (planning falls back to RRT-Connect). A folder
with a manifest that fails verification stops the service: ``ModelStoreError`` names the bad file.
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from service.errors import C2GError
from service.model import C2GRuntime, ModelLoadError
from service.model.manifest import MANIFEST_NAME

logger = logging.getLogger(__name__)


class ModelStoreError(C2GError):
    """The model store cannot be served: missing folder, or a model that fails verification."""


@dataclass(frozen=True)
class ServedModel:
    """One verified model: its runtime, the manifest as JSON and a version (sha256 of manifest.json, 16 hex)."""

    robot: str
    runtime: C2GRuntime
    manifest: dict[str, Any]
    version: str
    model_dir: Path


@dataclass(frozen=True)
class ModelStore:
    """Verified models by robot name, and the robots served without one."""

    path: Path
    models: dict[str, ServedModel] = field(default_factory=dict)
    robots_without_model: tuple[str, ...] = ()

    def runtime(self, robot: str) -> C2GRuntime | None:
        model = self.models.get(robot)
        return model.runtime if model is not None else None

    def version(self, robot: str) -> str | None:
        model = self.models.get(robot)
        return model.version if model is not None else None


def load_model_store(path: Path, robot_names: tuple[str, ...]) -> ModelStore:
    """Load and verify ``path/<robot>/`` for each robot that has a manifest there; raise ModelStoreError
    (naming the folder or file) when the store is missing or a model fails verification."""
    path = Path(path).expanduser().resolve()
    if not path.is_dir():
        raise ModelStoreError(f"model store {path} is not a directory; set C2G_MODEL_STORE to a folder of "
                              f"<robot>/manifest.json model folders")
    models, without = {}, []
    for robot in robot_names:
        model_dir = path / robot
        manifest_path = model_dir / MANIFEST_NAME
        if not manifest_path.is_file():
            without.append(robot)
            continue
        try:
            runtime = C2GRuntime.load(model_dir)
        except ModelLoadError as error:
            raise ModelStoreError(f"model for robot {robot!r} failed verification: {error}") from None
        if runtime.manifest.robot != robot:
            raise ModelStoreError(f"{manifest_path}: manifest is for robot {runtime.manifest.robot!r}; expected "
                                  f"{robot!r} (the folder name)")
        raw = manifest_path.read_bytes()
        models[robot] = ServedModel(robot, runtime, json.loads(raw), hashlib.sha256(raw).hexdigest()[:16],
                                    model_dir)
        logger.info("model for %s verified (%s)", robot, models[robot].version)
    if without:
        logger.warning("no model for %s in %s: these robots plan with RRT-Connect", ", ".join(without), path)
    return ModelStore(path, models, tuple(without))
