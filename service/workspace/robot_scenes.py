"""Random-scene parameters for robots that are not built in: the robot folder's ``scenes.json``, or defaults scaled
to the arm's reach (the built-in robots' hand-tuned options are service.workspace.generators.ROBOT_SCENES).

``scenes.json`` is ``{"kind": "table_cuboids", ...}`` with TableCuboidsOptions fields (boxes on the table around a
3-D arm) or ``{"kind": "circles", ...}`` with CirclesSceneOptions fields (a planar arm); omitted fields keep the
reach-scaled defaults.
"""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path
from typing import Any

from service.errors import InvalidWorkspaceError
from service.workspace.generators import CirclesSceneOptions, TableCuboidsOptions

KINDS = {"table_cuboids": TableCuboidsOptions, "circles": CirclesSceneOptions}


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
    unknown = sorted(set(raw) - allowed - {"kind"})
    if unknown:
        raise InvalidWorkspaceError(f"{where}: unknown fields {', '.join(unknown)}; expected some of "
                                    f"{', '.join(sorted(allowed))}")
    values = {f.name: raw.get(f.name, getattr(defaults, f.name)) for f in fields(cls)}
    try:
        return cls(**values)
    except TypeError as error:
        raise InvalidWorkspaceError(f"{where}: {error}") from None


def robot_scene_options(robot_name: str) -> CirclesSceneOptions | TableCuboidsOptions:
    """The scene options of a robot from the model stores (UnknownRobotError when there is none)."""
    from service.robots import load_robot, robot_folder  # robots -> workspace would be circular at import
    from service.robots.defaults import reach_m
    from service.robots.registry import ROBOT_SCENES as SCENES_FILE

    folder = robot_folder(robot_name)
    robot = load_robot(robot_name)
    defaults = default_scene_options(robot.workspace_dim, reach_m(robot.parsed))
    path = Path(folder) / SCENES_FILE
    if not path.is_file():
        return defaults
    try:
        raw = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise InvalidWorkspaceError(f"{path}: cannot read ({error}); expected a JSON object") from None
    return scene_options_from_json(raw, defaults, str(path))
