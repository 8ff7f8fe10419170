"""Random-scene parameters for every robot of the model stores, and the scene part of registering one: the built-in
robots' hand-tuned options (service.workspace.generators.ROBOT_SCENES), else the robot folder's ``scenes.json``, or
defaults scaled to the arm's reach.

``scenes.json`` is ``{"kind": "table_cuboids", ...}`` with TableCuboidsOptions fields (boxes on the table around a
3-D arm) or ``{"kind": "circles", ...}`` with CirclesSceneOptions fields (a planar arm); omitted fields keep the
reach-scaled defaults. A table arm's file may also hold ``"family_geometry": {...}`` with ArmGeometry fields, what
the narrow-passage families (bookshelf, cage, ...) are sized from; omitted fields are derived from the robot
(ArmGeometry.of_robot).
"""

from __future__ import annotations

import json
import os
from dataclasses import fields
from pathlib import Path
from typing import Any

from service.errors import InvalidWorkspaceError, UnknownRobotError, URDFError
from service.robots import RobotModel, load_robot, robot_folder
from service.robots.defaults import reach_m
from service.robots.register import register_robot
from service.robots.registry import ROBOT_SCENES as SCENES_FILE
from service.workspace.families_table import ArmGeometry
from service.workspace.generators import (
    ROBOT_SCENES,
    CirclesSceneOptions,
    TableCuboidsOptions,
    random_circles,
    random_table_cuboids,
)
from service.workspace.workspace import Workspace

KINDS = {"table_cuboids": TableCuboidsOptions, "circles": CirclesSceneOptions}
FAMILY_GEOMETRY = "family_geometry"


def default_scene_options(workspace_dim: int, reach_m: float) -> CirclesSceneOptions | TableCuboidsOptions:
    """Options scaled to an arm reaching ``reach_m`` (m): the built-in robots' proportions (gen3: reach 1.2 m,
    4-8 boxes of 0.1-0.4 m, 0.1-0.7 m tall, 0.3-0.85 m from the base)."""
    r = float(reach_m)
    if workspace_dim == 2:
        return CirclesSceneOptions(radius_min_m=0.05 * r, radius_max_m=0.2 * r, extent_m=1.1 * r,
                                   keepout_radius_m=0.15 * r)
    return TableCuboidsOptions(n_boxes_min=3, n_boxes_max=6, size_min_m=0.08 * r, size_max_m=0.33 * r,
                               height_min_m=0.08 * r, height_max_m=0.58 * r, r_min_m=0.25 * r, r_max_m=0.7 * r,
                               keepout_radius_m=0.17 * r)


def scene_options_json(options: CirclesSceneOptions | TableCuboidsOptions) -> dict[str, Any]:
    """``options`` as scenes.json holds them."""
    kind = next(k for k, cls in KINDS.items() if isinstance(options, cls))
    return {"kind": kind, **{f.name: getattr(options, f.name) for f in fields(options)}}


def scene_options_from_json(raw: Any, defaults: CirclesSceneOptions | TableCuboidsOptions,
                            where: str = "scenes.json") -> CirclesSceneOptions | TableCuboidsOptions:
    """Options from a scenes.json object over ``defaults``; InvalidWorkspaceError names what was expected."""
    if not isinstance(raw, dict) or raw.get("kind") not in KINDS:
        raise InvalidWorkspaceError(f"{where}: expected an object with \"kind\": one of {', '.join(KINDS)}")
    cls = KINDS[raw["kind"]]
    if not isinstance(defaults, cls):
        defaults = cls()
    allowed = {f.name for f in fields(cls)}
    unknown = sorted(set(raw) - allowed - {"kind", FAMILY_GEOMETRY})
    if unknown:
        raise InvalidWorkspaceError(f"{where}: unknown fields {', '.join(unknown)}; expected some of "
                                    f"{', '.join(sorted(allowed))}")
    values = {f.name: raw.get(f.name, getattr(defaults, f.name)) for f in fields(cls)}
    try:
        return cls(**values)
    except TypeError as error:
        raise InvalidWorkspaceError(f"{where}: {error}") from None


def _robot_and_scenes(robot_name: str):
    """The robot model, its folder's scenes.json object (None without one) and the file's path."""
    path = Path(robot_folder(robot_name)) / SCENES_FILE
    robot = load_robot(robot_name)
    if not path.is_file():
        return robot, None, path
    try:
        return robot, json.loads(path.read_text()), path
    except (OSError, json.JSONDecodeError) as error:
        raise InvalidWorkspaceError(f"{path}: cannot read ({error}); expected a JSON object") from None


def robot_scene_options(robot_name: str) -> CirclesSceneOptions | TableCuboidsOptions:
    """The scene options of a robot from the model stores (UnknownRobotError when there is none)."""
    robot, raw, path = _robot_and_scenes(robot_name)
    defaults = default_scene_options(robot.workspace_dim, reach_m(robot.parsed))
    return defaults if raw is None else scene_options_from_json(raw, defaults, str(path))


_DERIVED: dict[int, tuple[object, float, ArmGeometry]] = {}


def _derived_geometry(robot, keepout_radius_m: float) -> ArmGeometry:
    """ArmGeometry.of_robot, once per loaded robot model (a model whose files change is a new object)."""
    held = _DERIVED.get(id(robot))
    if held is None or held[0] is not robot or held[1] != keepout_radius_m:
        held = _DERIVED[id(robot)] = (robot, keepout_radius_m, ArmGeometry.of_robot(robot, keepout_radius_m))
    return held[2]


def robot_family_geometry(robot_name: str) -> ArmGeometry | None:
    """What the table families are sized from for a robot of the model stores: scenes.json's
    ``family_geometry`` over ArmGeometry.of_robot; None for a robot without table scenes (a planar arm)."""
    options = robot_scene_options(robot_name)
    if not isinstance(options, TableCuboidsOptions):
        return None
    robot, raw, path = _robot_and_scenes(robot_name)
    override = (raw or {}).get(FAMILY_GEOMETRY, {})
    allowed = {f.name for f in fields(ArmGeometry)}
    if not isinstance(override, dict) or set(override) - allowed or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and v >= 0 for v in override.values()):
        raise InvalidWorkspaceError(f"{path}: {FAMILY_GEOMETRY} must be an object with non-negative numbers for "
                                    f"some of {', '.join(sorted(allowed))}; got {override!r}")
    derived = _derived_geometry(robot, options.keepout_radius_m)
    return ArmGeometry(**{f.name: float(override.get(f.name, getattr(derived, f.name))) for f in fields(ArmGeometry)})


def scene_options_for(robot_name: str) -> CirclesSceneOptions | TableCuboidsOptions:
    """Scene options for a robot: the built-in robots' (ROBOT_SCENES), else its folder's scenes.json or defaults
    scaled to its reach; UnknownRobotError lists the robots."""
    if not isinstance(robot_name, str):
        raise UnknownRobotError(robot_name, tuple(ROBOT_SCENES))
    if robot_name in ROBOT_SCENES:
        return ROBOT_SCENES[robot_name]
    return robot_scene_options(robot_name)


def random_workspace(robot_name: str, seed: int) -> Workspace:
    """A random scene for `robot_name` with its default options (circles for planar2, else cuboids)."""
    opts = scene_options_for(robot_name)
    if isinstance(opts, CirclesSceneOptions):
        return random_circles(seed, opts)
    return random_table_cuboids(seed, opts)


def register_robot_with_scenes(urdf: str | os.PathLike, name: str, store: str | os.PathLike,
                               settings: str | os.PathLike | None = None, scenes: str | os.PathLike | None = None,
                               **register: Any) -> RobotModel:
    """``service.robots.register.register_robot`` (its other arguments in ``register``), with the folder's
    scenes.json: the parameters in the JSON file ``scenes`` (omitted fields from the defaults scaled to the arm's
    reach), else those defaults. A bad file aborts the registration (URDFError naming it)."""

    def write_scenes(folder: Path, robot: RobotModel) -> None:
        defaults = default_scene_options(robot.workspace_dim, reach_m(robot.parsed))
        options = defaults
        if scenes is not None:
            try:
                raw = json.loads(Path(scenes).read_text())
            except (OSError, ValueError) as error:
                raise URDFError(f"scene parameters {scenes} cannot be read as JSON: {error}") from error
            options = scene_options_from_json(raw, defaults, str(scenes))
        (folder / SCENES_FILE).write_text(json.dumps(scene_options_json(options), indent=2) + "\n")

    return register_robot(urdf, name, store, settings, extra_files=write_scenes, **register)
