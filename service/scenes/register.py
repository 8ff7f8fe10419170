"""The scene part of registering a robot: its folder's ``scenes.json``, written with every default
(service.scenes.robot_scenes), so that an own robot is read the same way as the built-in ones."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from service.errors import URDFError
from service.robots import RobotModel
from service.robots.defaults import reach_m
from service.robots.register import register_robot
from service.robots.registry import ROBOT_SCENES as SCENES_FILE
from service.scenes.families import checked_families, default_families
from service.scenes.robot_scenes import (
    DEFAULT_MODEL_KERNELS,
    DEFAULT_QUERY_MIN_L1_RAD,
    FAMILIES,
    FAMILY_GEOMETRY,
    MODEL_KERNELS,
    QUERY_MIN_L1,
    default_scene_options,
    robot_scenes_from_json,
    scene_options_json,
)


def scenes_json(robot: RobotModel, given: Any = None, where: str = "scenes.json") -> dict[str, Any]:
    """The scenes.json object of a new robot: ``given`` (a scenes.json object, or None) over the defaults, every
    field written out; InvalidWorkspaceError names ``where`` for a bad value."""
    defaults = default_scene_options(robot.workspace_dim, reach_m(robot.parsed))
    if given is None:
        given = scene_options_json(defaults)
    scenes = robot_scenes_from_json(given, defaults, where)
    families = (default_families(scenes.options) if scenes.families is None
                else checked_families(scenes.families, scenes.options, where))
    out = {**scene_options_json(scenes.options), **({FAMILY_GEOMETRY: scenes.family_geometry}
                                                   if scenes.family_geometry else {})}
    out |= {FAMILIES: list(families), QUERY_MIN_L1: scenes.query_min_l1_rad, MODEL_KERNELS: scenes.model_kernels}
    return out


def register_robot_with_scenes(urdf: str | os.PathLike, name: str, store: str | os.PathLike,
                               settings: str | os.PathLike | None = None, scenes: str | os.PathLike | None = None,
                               **register: Any) -> RobotModel:
    """``service.robots.register.register_robot`` (its other arguments in ``register``), with the folder's
    scenes.json: the JSON file ``scenes`` (scenes.json's format; omitted fields from the defaults: options scaled
    to the arm's reach, the families of its kind, query distance DEFAULT_QUERY_MIN_L1_RAD, DEFAULT_MODEL_KERNELS
    kernels), else those defaults. A bad file aborts the registration (URDFError for unreadable JSON,
    InvalidWorkspaceError for a bad value, each naming the file)."""

    def write_scenes(folder: Path, robot: RobotModel) -> None:
        raw = None
        if scenes is not None:
            try:
                raw = json.loads(Path(scenes).read_text())
            except (OSError, ValueError) as error:
                raise URDFError(f"scene parameters {scenes} cannot be read as JSON: {error}") from error
        (folder / SCENES_FILE).write_text(json.dumps(scenes_json(robot, raw, str(scenes)), indent=2) + "\n")

    return register_robot(urdf, name, store, settings, extra_files=write_scenes, **register)


__all__ = ["DEFAULT_MODEL_KERNELS", "DEFAULT_QUERY_MIN_L1_RAD", "register_robot_with_scenes", "scenes_json"]
