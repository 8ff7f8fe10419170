"""The models the service serves: each robot folder's ``manifest.json``, verified (sha256s) at start-up.

Robots come from the model stores (service.robots.registry); a robot folder without a manifest and without model
files is served without a model (planning uses RRT-Connect alone). A manifest that fails verification, model
files without a manifest (an incomplete copy), or a pinned robot (``C2G_EXPECTED_MODELS``) whose model has another
version or none stop the service: ``ModelStoreError`` names the file or the versions.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from service.errors import C2GError, URDFError
from service.model import C2GRuntime, ModelLoadError
from service.model.manifest import MANIFEST_NAME, REQUIRED_FILES, read_manifest_robot
from service.planner.roadmap_repair import ROADMAP_FILE
from service.robots import RobotStoreError, available_robot_names, parse_stores, robot_folders

logger = logging.getLogger(__name__)

MODEL_FILE_PATTERNS = (*REQUIRED_FILES, "*.onnx", "*.npz")
"""Files that only a trained model puts in a robot folder: found without manifest.json, the copy is incomplete
(the robot's roadmap, ``roadmap.npz``, is robot data, not a model file)."""


class ModelStoreError(C2GError):
    """The model store cannot be served: missing folder, a model that fails verification or is incomplete, or a
    pinned version that is not the one found."""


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

    stores: tuple[Path, ...]
    models: dict[str, ServedModel] = field(default_factory=dict)
    robots_without_model: tuple[str, ...] = ()

    def runtime(self, robot: str) -> C2GRuntime | None:
        model = self.models.get(robot)
        return model.runtime if model is not None else None

    def version(self, robot: str) -> str | None:
        model = self.models.get(robot)
        return model.version if model is not None else None


def model_files_without_manifest(model_dir: Path) -> list[Path]:
    """The model files (MODEL_FILE_PATTERNS) in ``model_dir`` when it has no manifest.json; [] otherwise."""
    if (model_dir / MANIFEST_NAME).exists():
        return []
    return sorted({path for pattern in MODEL_FILE_PATTERNS for path in model_dir.glob(pattern)
                   if path.is_file() and path.name != ROADMAP_FILE})


def check_expected_versions(store: ModelStore, expected: Mapping[str, str], folders: Mapping[str, Path],
                            names: Sequence[str]) -> None:
    """ModelStoreError unless every pinned robot (``expected``: robot -> version) among ``names`` (the robots
    loaded) is served at that version; a pinned robot in no store is refused too."""
    problems = []
    for robot, version in expected.items():
        if robot in folders and robot not in names:
            continue
        if robot not in folders:
            problems.append(f"robot {robot!r} is pinned at version {version} but is in none of the model stores "
                            f"{', '.join(map(str, store.stores))}")
        elif robot not in store.models:
            problems.append(f"robot {robot!r} is pinned at version {version} but has no model (no "
                            f"{folders[robot] / MANIFEST_NAME})")
        elif store.models[robot].version != version:
            problems.append(f"robot {robot!r} is pinned at version {version} but its model "
                            f"({folders[robot] / MANIFEST_NAME}) has version {store.models[robot].version}")
    if problems:
        raise ModelStoreError(f"C2G_EXPECTED_MODELS: {'; '.join(problems)}")


def load_model_store(stores: str | Path | Sequence[Path], robot_names: tuple[str, ...] | None = None,
                     expected: Mapping[str, str] | None = None) -> ModelStore:
    """Load and verify the model of each robot in ``stores`` (all of them, or ``robot_names``) that has a manifest;
    raise ModelStoreError (naming the folder or file) when a store is missing, a model fails verification, a folder
    holds model files but no manifest, or a robot pinned in ``expected`` (robot -> version) is served at another
    version or without a model."""
    try:
        stores = parse_stores(stores)
        folders = robot_folders(stores)
        names = available_robot_names(stores) if robot_names is None else robot_names
    except (RobotStoreError, URDFError) as error:
        raise ModelStoreError(str(error)) from None
    if not folders:
        raise ModelStoreError(f"no robot in the model store(s) {', '.join(map(str, stores))}; expected "
                              f"<robot>/robot.urdf folders (set C2G_MODEL_STORE)")
    models, without = {}, []
    for robot in names:
        if robot not in folders:
            raise ModelStoreError(f"robot {robot!r} is in none of the model stores {', '.join(map(str, stores))}")
        model_dir = folders[robot]
        manifest_path = model_dir / MANIFEST_NAME
        if not manifest_path.is_file():
            orphans = model_files_without_manifest(model_dir)
            if orphans:
                raise ModelStoreError(f"model for robot {robot!r} is incomplete: {', '.join(map(str, orphans))} "
                                      f"without {manifest_path}; expected the exported model's {MANIFEST_NAME} "
                                      f"beside it (copy the whole model folder), or no model files (RRT-Connect "
                                      f"alone)")
            without.append(robot)
            continue
        try:
            named = read_manifest_robot(model_dir)
            if named != robot:
                raise ModelStoreError(f"{manifest_path}: manifest is for robot {named!r}; expected {robot!r} (the "
                                      f"folder name)")
            runtime = C2GRuntime.load(model_dir)
        except ModelLoadError as error:
            raise ModelStoreError(f"model for robot {robot!r} failed verification: {error}") from None
        raw = manifest_path.read_bytes()
        models[robot] = ServedModel(robot, runtime, json.loads(raw), hashlib.sha256(raw).hexdigest()[:16],
                                    model_dir)
        logger.info("model for %s verified (%s)", robot, models[robot].version)
    store = ModelStore(stores, models, tuple(without))
    if expected:
        check_expected_versions(store, expected, folders, names)
    if without:
        logger.warning("no model for %s: these robots plan with RRT-Connect alone", ", ".join(without))
    return store
