"""Bring your own robot: write its URDF, planning settings and scene parameters into a model store folder.

``register_robot`` checks the URDF (a single serial chain, primitive collision geometry, joint limits: URDFError
names the element otherwise), then writes ``<store>/<name>/robot.urdf``, ``robot.json`` (given, else derived from
the URDF: service.robots.defaults) and ``scenes.json`` (given, else scaled to the arm's reach), and loads the
result to prove it. Registering the same URDF again keeps the folder (and any model in it); a different URDF
under an existing name is refused.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from pathlib import Path

from service.errors import C2GError
from service.robots.defaults import default_settings, reach_m, settings_json
from service.robots.model import RobotModel, build_robot_model
from service.robots.registry import ROBOT_SCENES, ROBOT_SETTINGS, ROBOT_URDF, load_robot_folder
from service.robots.urdf_loader import load_urdf

NAME_PATTERN = re.compile(r"^[a-z][a-z0-9_-]{0,63}$")


class RobotRegistrationError(C2GError):
    """A robot that cannot be registered under that name or in that store."""


def _write_text(path: Path, text: str) -> None:
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as handle:
        handle.write(text)
    os.replace(handle.name, path)


def register_robot(urdf: str | os.PathLike, name: str, store: str | os.PathLike,
                   settings: str | os.PathLike | None = None, scenes: str | os.PathLike | None = None) -> RobotModel:
    """Register ``urdf`` as robot ``name`` in ``store`` (see the module docstring) -> the loaded robot."""
    from service.workspace.robot_scenes import default_scene_options, scene_options_from_json, scene_options_json

    if not NAME_PATTERN.match(name):
        raise RobotRegistrationError(f"robot name {name!r} must be lower-case letters, digits, '_' or '-', starting "
                                     f"with a letter (at most 64 characters): it names a folder and an API path")
    store = Path(store).expanduser().resolve()
    if not store.is_dir():
        raise RobotRegistrationError(f"model store {store} is not a directory; create it or choose another")
    parsed = load_urdf(Path(urdf))
    folder = store / name
    if (folder / ROBOT_URDF).is_file():
        existing = load_urdf(folder / ROBOT_URDF)
        if existing.sha256 != parsed.sha256:
            raise RobotRegistrationError(f"{folder} already holds a robot {name!r} with a different URDF (sha256 "
                                         f"{existing.sha256[:12]}, yours {parsed.sha256[:12]}); choose another name "
                                         f"or remove that folder")
    folder.mkdir(exist_ok=True)
    if not (folder / ROBOT_URDF).is_file():
        shutil.copyfile(urdf, folder / ROBOT_URDF)
    if settings is not None:
        build_robot_model(name, folder / ROBOT_URDF, Path(settings))  # check before copying
        shutil.copyfile(settings, folder / ROBOT_SETTINGS)
    elif not (folder / ROBOT_SETTINGS).is_file():
        _write_text(folder / ROBOT_SETTINGS, json.dumps(settings_json(default_settings(parsed)), indent=2) + "\n")
    robot = load_robot_folder(folder)
    defaults = default_scene_options(robot.workspace_dim, reach_m(parsed))
    if scenes is not None:
        raw = json.loads(Path(scenes).read_text())
        options = scene_options_from_json(raw, defaults, str(scenes))
        _write_text(folder / ROBOT_SCENES, json.dumps(scene_options_json(options), indent=2) + "\n")
    elif not (folder / ROBOT_SCENES).is_file():
        _write_text(folder / ROBOT_SCENES, json.dumps(scene_options_json(defaults), indent=2) + "\n")
    return robot
