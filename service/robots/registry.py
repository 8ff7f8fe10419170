"""Robots discovered from model stores: every ``<store>/<robot>/robot.urdf`` is a robot named after its folder.

A robot folder holds ``robot.urdf`` (primitives or meshes in ``meshes/``, covered for the fast checker by
``spheres.json``), optionally ``robot.json`` (planning settings;
derived from the URDF when absent, see service.robots.defaults) and ``scenes.json`` (random-scene parameters),
and, once trained, the model files (``manifest.json``, ``encoder.onnx``, ``head.npz``). The stores are
``C2G_MODEL_STORE`` (several folders joined by ``os.pathsep``) or the shipped ``model_store/``; where two stores
hold the same robot name, the first store wins (a warning names both folders).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from functools import cache
from pathlib import Path

from service.errors import C2GError, UnknownRobotError, URDFError
from service.robots.model import RobotModel, build_robot_model

logger = logging.getLogger(__name__)

SHIPPED_MODEL_STORE = Path(__file__).resolve().parents[2] / "model_store"
"""The shipped model store, ``model_store/`` beside ``service/``: planar2, arm3 and gen3. In a checkout (or an
editable install) the repository's folder; in an installed wheel the data-only package ``model_store`` that
pyproject.toml ships beside ``service`` in the same site-packages, so no ``C2G_MODEL_STORE`` is needed there."""
ROBOT_URDF = "robot.urdf"
ROBOT_SETTINGS = "robot.json"
ROBOT_SCENES = "scenes.json"
ROBOT_SPHERES = "spheres.json"  # the sphere covers of the robot's meshes (service.robots.covers)
STORE_ENV = "C2G_MODEL_STORE"


class RobotStoreError(C2GError):
    """A model store that cannot be read: not a folder, or no robot in any store."""


def parse_stores(text: str | os.PathLike | Sequence[str | os.PathLike]) -> tuple[Path, ...]:
    """Store folders from ``a:b`` (``os.pathsep``), one path, or a sequence of paths; empty parts are skipped."""
    parts = str(text).split(os.pathsep) if isinstance(text, str | os.PathLike) else [str(p) for p in text]
    stores = tuple(Path(p).expanduser().resolve() for p in parts if p.strip())
    if not stores:
        raise RobotStoreError(f"no model store given; expected one or more folders joined by {os.pathsep!r}")
    return stores


def default_stores() -> tuple[Path, ...]:
    """``$C2G_MODEL_STORE`` when set, else the shipped model store."""
    value = os.environ.get(STORE_ENV, "")
    return parse_stores(value) if value.strip() else (SHIPPED_MODEL_STORE,)


def robot_folders(stores: Sequence[Path] | None = None) -> dict[str, Path]:
    """Robot name -> folder for every ``<store>/<name>/robot.urdf``, first store first, names sorted within one."""
    stores = default_stores() if stores is None else parse_stores(stores)
    found: dict[str, Path] = {}
    for store in stores:
        if not store.is_dir():
            raise RobotStoreError(f"model store {store} is not a directory; set {STORE_ENV} to folders of "
                                  f"<robot>/{ROBOT_URDF} folders, joined by {os.pathsep!r}")
        for folder in sorted(p for p in store.iterdir() if (p / ROBOT_URDF).is_file() and not p.name.startswith(".")):
            if folder.name in found:
                logger.warning("robot %r in %s is shadowed by %s (the first store wins)", folder.name, folder,
                               found[folder.name])
                continue
            found[folder.name] = folder
    return found


def robot_folder(name: str, stores: Sequence[Path] | None = None) -> Path:
    """The folder of robot ``name``; UnknownRobotError lists the robots found."""
    folders = robot_folders(stores)
    if name not in folders:
        raise UnknownRobotError(name, available_robot_names(stores))
    return folders[name]


@cache
def _load_folder(folder: Path, name: str, stamp: tuple[float, ...]) -> RobotModel:
    settings = folder / ROBOT_SETTINGS
    return build_robot_model(name, folder / ROBOT_URDF, settings if settings.is_file() else None,
                             covers_path=folder / ROBOT_SPHERES)


def _stamp(folder: Path) -> tuple[float, ...]:
    """Modification times of the robot's files: a robot rewritten in place is loaded again."""
    return tuple((folder / f).stat().st_mtime if (folder / f).is_file() else 0.0
                 for f in (ROBOT_URDF, ROBOT_SETTINGS, ROBOT_SPHERES))


def load_robot_folder(folder: str | os.PathLike, name: str | None = None) -> RobotModel:
    """The robot defined in ``folder`` (robot.urdf, optional robot.json), called ``name`` (default: the folder's
    name); cached until its files change."""
    folder = Path(folder).expanduser().resolve()
    if not (folder / ROBOT_URDF).is_file():
        raise URDFError(f"{folder} holds no {ROBOT_URDF}; a robot folder needs its URDF (and optionally "
                        f"{ROBOT_SETTINGS})")
    return _load_folder(folder, name or folder.name, _stamp(folder))


def load_robot(name: str, stores: Sequence[Path] | None = None) -> RobotModel:
    """The robot called ``name`` in the stores (built once, then shared); UnknownRobotError lists the names."""
    return load_robot_folder(robot_folder(name, stores))


def available_robot_names(stores: Sequence[Path] | None = None) -> tuple[str, ...]:
    """Every robot in the stores, fewest joints first (then by name): planar2, arm3, gen3 in the shipped one."""
    robots = [load_robot_folder(folder) for folder in robot_folders(stores).values()]
    return tuple(r.name for r in sorted(robots, key=lambda r: (r.dof, r.name)))
