"""Bring your own robot: write its URDF, meshes, planning settings, sphere covers and scene parameters into a model
store folder.

``register_robot`` reads the vendor's URDF unedited: it picks the planned chain (``selection``: base, tip, locked
joints; service.robots.urdf_tree), finds its collision meshes (``package_paths``, ``$ROS_PACKAGE_PATH``, the URDF's
ancestors) and reports every problem at once (URDFError). It then writes, into a staging folder that is renamed into
place only when complete (nothing half-written is ever left in the store):

- ``robot.urdf``: the URDF with each collision mesh's filename pointing at its copy in ``meshes/``;
- ``meshes/``: the collision meshes (copied as they are);
- ``robot.json``: planning settings (given, else derived: service.robots.defaults), with the chain;
- ``spheres.json``: the meshes' sphere covers for the fast checker (service.robots.covers), fitted once here;
- whatever ``extra_files`` writes for the loaded robot (the scene layer's ``scenes.json``:
  service.scenes.register.register_robot_with_scenes).

Registering the same URDF again keeps the folder (and any model in it); a different URDF under an existing name
is refused.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

from service.errors import C2GError
from service.robots.covers import DEFAULT_MAX_SPHERES, DEFAULT_TARGET_OVERSHOOT_M, compute_covers, write_covers
from service.robots.defaults import default_settings, settings_json
from service.robots.meshes import MeshProblem, resolve_mesh, search_paths
from service.robots.model import RobotModel, build_robot_model
from service.robots.registry import ROBOT_SETTINGS, ROBOT_SPHERES, ROBOT_URDF, load_robot_folder
from service.robots.self_collision import SAMPLES
from service.robots.settings import load_robot_settings
from service.robots.urdf_loader import load_urdf
from service.robots.urdf_tree import ChainSelection

NAME_PATTERN = re.compile(r"^[a-z][a-z0-9_-]{0,63}$")
MESH_FOLDER = "meshes"


class RobotRegistrationError(C2GError):
    """A robot that cannot be registered under that name or in that store."""


@dataclass(frozen=True)
class CoverFitting:
    """Sphere covers: target overshoot (m) and spheres per mesh at most; configurations sampled for self-collision."""

    overshoot_m: float = DEFAULT_TARGET_OVERSHOOT_M
    max_spheres: int = DEFAULT_MAX_SPHERES
    self_collision_samples: int = SAMPLES


def _write_text(path: Path, text: str) -> None:
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as handle:
        handle.write(text)
    os.replace(handle.name, path)


def self_contained_urdf(urdf: Path, package_paths: Sequence[Path]) -> tuple[str, dict[str, Path]]:
    """The URDF's text with every collision mesh renamed ``meshes/<k>-<file>``, and {new name: source file}.

    Visual meshes are left as they are (planning never reads them)."""
    tree = etree.fromstring(Path(urdf).read_bytes())
    copies: dict[Path, str] = {}
    for mesh in tree.iterfind("link/collision/geometry/mesh"):
        try:
            source = resolve_mesh(mesh.get("filename", ""), Path(urdf), package_paths).resolve()
        except MeshProblem:
            continue  # load_urdf has already reported it; nothing is written
        if source not in copies:
            copies[source] = f"{MESH_FOLDER}/{len(copies)}-{source.name}"
        mesh.set("filename", copies[source])
    if not copies:  # primitives only: the file as it is
        return Path(urdf).read_text(), {}
    text = etree.tostring(tree, xml_declaration=True, encoding="utf-8").decode() + "\n"
    return text, {name: source for source, name in copies.items()}


def register_robot(urdf: str | os.PathLike, name: str, store: str | os.PathLike,
                   settings: str | os.PathLike | None = None, selection: ChainSelection | None = None,
                   package_paths: Sequence[str | os.PathLike] = (), fitting: CoverFitting = CoverFitting(),
                   extra_files: Callable[[Path, RobotModel], None] | None = None) -> RobotModel:
    """Register ``urdf`` as robot ``name`` in ``store`` (see the module docstring) -> the loaded robot.
    ``fitting`` says how closely the sphere covers fit and how many configurations the self-collision pairs are
    sampled at (coarser is faster: tests use it). ``extra_files(folder, robot)`` may add files to the staging
    folder once the robot loads from it (its errors abort the registration like any other)."""
    if not NAME_PATTERN.match(name):
        raise RobotRegistrationError(f"robot name {name!r} must be lower-case letters, digits, '_' or '-', starting "
                                     f"with a letter (at most 64 characters): it names a folder and an API path")
    store = Path(store).expanduser().resolve()
    if not store.is_dir():
        raise RobotRegistrationError(f"model store {store} is not a directory; create it or choose another")
    urdf = Path(urdf)
    searched = search_paths(package_paths)
    if settings is not None:
        given = load_robot_settings(Path(settings))
        if selection not in (None, ChainSelection()) and selection != given.chain:
            raise RobotRegistrationError(f"--base/--tip/--lock disagree with the chain in {settings}; give one or "
                                         "the other")
        selection = given.chain
    load_urdf(urdf, selection, searched)  # every problem of the URDF, before anything is written
    text, meshes = self_contained_urdf(urdf, searched)
    folder = store / name
    if (folder / ROBOT_URDF).is_file():
        existing = (folder / ROBOT_URDF).read_text()
        if existing != text:
            raise RobotRegistrationError(f"{folder} already holds a robot {name!r} with a different URDF; choose "
                                         "another name or remove that folder")
        return load_robot_folder(folder)
    if folder.exists():
        raise RobotRegistrationError(f"{folder} exists but holds no {ROBOT_URDF}; remove it or choose another name")
    staging = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=store))
    try:
        _write_folder(staging, text, meshes, selection, settings, fitting, extra_files)
        load_robot_folder(staging, name)  # proves the folder loads as the service will load it
        os.rename(staging, folder)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return load_robot_folder(folder)


def _write_folder(folder: Path, text: str, meshes: dict[str, Path], selection: ChainSelection | None,
                  settings: str | os.PathLike | None, fitting: CoverFitting,
                  extra_files: Callable[[Path, RobotModel], None] | None) -> None:
    if meshes:
        (folder / MESH_FOLDER).mkdir()
    for copy, source in meshes.items():
        shutil.copyfile(source, folder / copy)
    _write_text(folder / ROBOT_URDF, text)
    parsed = load_urdf(folder / ROBOT_URDF, selection)
    covers = compute_covers(parsed.shapes, fitting.overshoot_m, fitting.max_spheres)
    if any(cover is not None for cover in covers):
        write_covers(folder / ROBOT_SPHERES, parsed.shapes, covers, fitting.overshoot_m)
    if settings is not None:
        build_robot_model(folder.name, folder / ROBOT_URDF, Path(settings), folder / ROBOT_SPHERES)  # check first
        shutil.copyfile(settings, folder / ROBOT_SETTINGS)
    else:
        derived = default_settings(parsed, covers, samples=fitting.self_collision_samples)
        _write_text(folder / ROBOT_SETTINGS, json.dumps(settings_json(derived), indent=2) + "\n")
    robot = build_robot_model(folder.name, folder / ROBOT_URDF, folder / ROBOT_SETTINGS, folder / ROBOT_SPHERES)
    if extra_files is not None:
        extra_files(folder, robot)
