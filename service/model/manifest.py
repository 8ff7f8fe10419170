"""`manifest.json` of an exported model: what it is for, how it was trained, and the sha256 of every file.

A model directory holds ``encoder.onnx`` (points (1, N, point_dim) float32 m -> centres and inverse widths
(1, K, input_dim)), ``head.npz`` (the shared layers after the kernels) and ``manifest.json``. Loading
verifies every listed file against its sha256 and the robot's URDF against the one the model was
trained for, so a served model is exactly the exported one.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from service.errors import UnknownRobotError, URDFError
from service.model.config import ModelConfig
from service.model.errors import ModelLoadError
from service.robots import load_robot, load_robot_folder
from service.robots.registry import ROBOT_URDF

MANIFEST_FORMAT_VERSION = 1
MANIFEST_NAME = "manifest.json"
ENCODER_FILE = "encoder.onnx"
HEAD_FILE = "head.npz"
REQUIRED_FILES = (ENCODER_FILE, HEAD_FILE)
REQUIRED_KEYS = ("format_version", "robot", "urdf_sha256", "model_config", "points_expected", "normalisation",
                 "training", "held_out_metrics", "created_utc", "package_versions", "files")


@dataclass(frozen=True)
class Manifest:
    """A verified manifest. ``files`` maps file name -> sha256 hex; ``model_dir`` is where they lie."""

    model_dir: Path
    format_version: int
    robot: str
    urdf_sha256: str
    config: ModelConfig
    points_expected: int
    normalisation: dict[str, Any]
    training: dict[str, Any]
    held_out_metrics: dict[str, Any]
    created_utc: str
    package_versions: dict[str, str]
    files: dict[str, str]

    def path(self, name: str) -> Path:
        """Absolute path of the listed file ``name``."""
        return self.model_dir / name


def file_sha256(path: Path) -> str:
    """Hex sha256 of the file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def normalisation_for(config: ModelConfig) -> dict[str, Any]:
    """Feature normalisation of ``config``: per joint centre and half range (rad; None for continuous joints,
    which map to (cos, sin)) and the point scale (m)."""
    centres, halves = [], []
    for continuous, lower, upper in zip(config.continuous, config.lower_rad, config.upper_rad, strict=True):
        centres.append(None if continuous else (upper + lower) / 2)
        halves.append(None if continuous else (upper - lower) / 2)
    return {"continuous": list(config.continuous), "joint_centres_rad": centres, "joint_half_ranges_rad": halves,
            "point_scale_m": config.point_scale_m}


def resolve_model_dir(model_dir: str | os.PathLike) -> Path:
    """The model directory for ``model_dir`` given as the directory or as its manifest.json."""
    path = Path(model_dir)
    return path.parent if path.name == MANIFEST_NAME and not path.is_dir() else path


def write_manifest(model_dir: Path, config: ModelConfig, *, training: dict, held_out_metrics: dict,
                   package_versions: dict[str, str], files: tuple[str, ...] = REQUIRED_FILES) -> Path:
    """Hash ``files`` (already in ``model_dir``) and write manifest.json atomically -> its path."""
    model_dir = Path(model_dir)
    robot = load_robot(config.robot)
    raw = {
        "format_version": MANIFEST_FORMAT_VERSION,
        "robot": config.robot,
        "urdf_sha256": robot.urdf_sha256,
        "model_config": config.to_dict(),
        "points_expected": config.points_expected,
        "normalisation": normalisation_for(config),
        "training": training,
        "held_out_metrics": held_out_metrics,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "package_versions": package_versions,
        "files": {name: file_sha256(model_dir / name) for name in files},
    }
    target = model_dir / MANIFEST_NAME
    handle, temporary = tempfile.mkstemp(dir=model_dir, prefix=".manifest-", suffix=".json")
    with os.fdopen(handle, "w") as stream:
        json.dump(raw, stream, indent=2, sort_keys=True)
        stream.write("\n")
    os.chmod(temporary, 0o644)  # mkstemp makes 0600; the service may run as another user (Docker)
    os.replace(temporary, target)
    return target


def read_manifest_robot(model_dir: Path) -> str | None:
    """The robot named by model_dir's manifest, None if there is none; ModelLoadError if it cannot be read."""
    path = Path(model_dir) / MANIFEST_NAME
    if not path.exists():
        return None
    robot = _read_json(path).get("robot")
    if not isinstance(robot, str):
        raise ModelLoadError(f"{path}: expected a string 'robot' entry; got {robot!r}")
    return robot


def load_manifest(model_dir: str | os.PathLike) -> Manifest:
    """Read and verify ``model_dir``/manifest.json (or that file itself); ModelLoadError names what is wrong."""
    model_dir = resolve_model_dir(model_dir).resolve()
    path = model_dir / MANIFEST_NAME
    if not path.is_file():
        raise ModelLoadError(f"{path}: no model manifest; expected {MANIFEST_NAME} with {', '.join(REQUIRED_FILES)} "
                             f"beside it (written by training.export.export_run)")
    raw = _read_json(path)
    missing = [key for key in REQUIRED_KEYS if key not in raw]
    if missing:
        raise ModelLoadError(f"{path}: missing keys {', '.join(missing)}; expected all of {', '.join(REQUIRED_KEYS)}")
    if raw["format_version"] != MANIFEST_FORMAT_VERSION:
        raise ModelLoadError(f"{path}: unknown format_version {raw['format_version']!r}; expected "
                             f"{MANIFEST_FORMAT_VERSION} (re-export the model with this version of c2g)")
    config = _config(path, raw)
    _check_robot(path, raw, config)
    files = _check_files(path, model_dir, raw["files"])
    return Manifest(model_dir=model_dir, format_version=raw["format_version"], robot=raw["robot"],
                    urdf_sha256=raw["urdf_sha256"], config=config, points_expected=int(raw["points_expected"]),
                    normalisation=raw["normalisation"], training=raw["training"],
                    held_out_metrics=raw["held_out_metrics"], created_utc=raw["created_utc"],
                    package_versions=raw["package_versions"], files=files)


def _read_json(path: Path) -> dict:
    try:
        raw = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ModelLoadError(f"{path}: cannot read the manifest ({error}); expected a JSON object") from None
    if not isinstance(raw, dict):
        raise ModelLoadError(f"{path}: expected a JSON object; got {type(raw).__name__}")
    return raw


def _config(path: Path, raw: dict) -> ModelConfig:
    try:
        config = ModelConfig.from_dict(raw["model_config"])
    except (TypeError, AttributeError) as error:
        raise ModelLoadError(f"{path}: model_config is not a valid ModelConfig ({error})") from None
    if config.robot != raw["robot"]:
        raise ModelLoadError(f"{path}: model_config.robot {config.robot!r} differs from robot {raw['robot']!r}")
    if raw["points_expected"] != config.points_expected:
        raise ModelLoadError(f"{path}: points_expected {raw['points_expected']!r}; expected "
                             f"model_config.points_expected = {config.points_expected}")
    if raw["normalisation"] != normalisation_for(config):
        raise ModelLoadError(f"{path}: normalisation {raw['normalisation']!r} does not match model_config; "
                             f"expected {normalisation_for(config)!r}")
    return config


def _check_robot(path: Path, raw: dict, config: ModelConfig) -> None:
    """The robot beside the manifest (robot.urdf in the model folder) or, for a folder without one, the robot of
    that name in the model stores, must be the one the model was trained for."""
    try:
        if (path.parent / ROBOT_URDF).is_file():
            robot = load_robot_folder(path.parent, raw["robot"])
        else:
            robot = load_robot(raw["robot"])
    except (UnknownRobotError, URDFError) as error:
        raise ModelLoadError(f"{path}: {error}") from None
    if raw["urdf_sha256"] != robot.urdf_sha256:
        raise ModelLoadError(f"{path}: model trained for URDF sha256 {raw['urdf_sha256']}; robot {robot.name!r} "
                             f"URDF ({robot.urdf_path}) has sha256 {robot.urdf_sha256} (retrain or re-export)")
    continuous = tuple(bool(c) for c in robot.continuous_joints)
    if config.dof != robot.dof or config.continuous != continuous:
        raise ModelLoadError(f"{path}: model_config has dof {config.dof}, continuous {config.continuous}; robot "
                             f"{robot.name!r} expects dof {robot.dof}, continuous {continuous}")


def _check_files(path: Path, model_dir: Path, files: Any) -> dict[str, str]:
    if not isinstance(files, dict) or not all(isinstance(v, str) for v in files.values()):
        raise ModelLoadError(f"{path}: 'files' must map file names to sha256 hex strings; got {files!r}")
    absent = [name for name in REQUIRED_FILES if name not in files]
    if absent:
        raise ModelLoadError(f"{path}: 'files' does not list {', '.join(absent)}; expected {', '.join(REQUIRED_FILES)}")
    for name, expected in files.items():
        if Path(name).name != name or name in ("", ".", ".."):
            raise ModelLoadError(f"{path}: listed file {name!r} is not a plain file name in the model directory")
        file = model_dir / name
        if not file.is_file():
            raise ModelLoadError(f"{file}: missing; the manifest lists it with sha256 {expected}")
        actual = file_sha256(file)
        if actual != expected:
            raise ModelLoadError(f"{file}: sha256 {actual} does not match the manifest's {expected} "
                                 f"(corrupt or replaced file; re-export the model)")
    return dict(files)
