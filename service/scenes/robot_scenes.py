"""The per-robot data of scene generation, read from the robot folder's ``scenes.json`` (one loader for the
built-in robots and own ones): random-scene options, family geometry and families, the far-apart query distance
and the model's kernel count.

``scenes.json`` is ``{"kind": "table_cuboids", ...}`` with TableCuboidsOptions fields (boxes on the table around a
3-D arm) or ``{"kind": "circles", ...}`` with CirclesSceneOptions fields (a planar arm); omitted fields keep the
defaults scaled to the arm's reach (``default_scene_options``). Optional fields:

- ``"family_geometry": {...}``: ArmGeometry fields, what the narrow-passage families (bookshelf, cage, ...) of a
  table arm are sized from; omitted fields are derived from the robot (ArmGeometry.of_robot);
- ``"families": [...]``: the scene families of the robot (default: every family of its kind that is not sized for
  one robot, service.scenes.families);
- ``"query_min_l1_rad"``: Σ|goal - start| (rad) of a far-apart query in its random scenes (default π);
- ``"model_kernels"``: the RBF kernel count of its model (training's default; 64).

Registration (service.scenes.register) writes the file with these defaults.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from service.errors import InvalidWorkspaceError, UnknownRobotError
from service.robots import RobotModel, available_robot_names, load_robot, robot_folder
from service.robots.defaults import reach_m
from service.robots.registry import ROBOT_SCENES as SCENES_FILE
from service.scenes.families_table import ArmGeometry
from service.scenes.generators import CirclesSceneOptions, TableCuboidsOptions, random_circles, random_table_cuboids
from service.workspace.workspace import Workspace

KINDS = {"table_cuboids": TableCuboidsOptions, "circles": CirclesSceneOptions}
FAMILY_GEOMETRY = "family_geometry"
FAMILIES = "families"
QUERY_MIN_L1 = "query_min_l1_rad"
MODEL_KERNELS = "model_kernels"
EXTRA_FIELDS = (FAMILY_GEOMETRY, FAMILIES, QUERY_MIN_L1, MODEL_KERNELS)
DEFAULT_QUERY_MIN_L1_RAD = math.pi
"""Σ|goal - start| (rad) of a far-apart query for a robot whose scenes.json does not say (180°)."""
PASSAGE_QUERY_SHARE = 0.5
"""A query between a passage family's regions needs this share of the robot's far-apart distance."""
DEFAULT_MODEL_KERNELS = 64

SceneOptions = CirclesSceneOptions | TableCuboidsOptions


@dataclass(frozen=True)
class RobotScenes:
    """A robot's scenes.json over the defaults. ``family_geometry``: the file's ArmGeometry fields (m; the rest
    derived); ``families``: the file's family names (None: the kind's defaults); ``path``: the file (it may not
    exist)."""

    options: SceneOptions
    family_geometry: dict[str, float]
    families: tuple[str, ...] | None
    query_min_l1_rad: float
    model_kernels: int
    path: Path


def default_scene_options(workspace_dim: int, reach_m: float) -> SceneOptions:
    """Options scaled to an arm reaching ``reach_m`` (m): the built-in robots' proportions (gen3: reach 1.2 m,
    4-8 boxes of 0.1-0.4 m, 0.1-0.7 m tall, 0.3-0.85 m from the base)."""
    r = float(reach_m)
    if workspace_dim == 2:
        return CirclesSceneOptions(radius_min_m=0.05 * r, radius_max_m=0.2 * r, extent_m=1.1 * r,
                                   keepout_radius_m=0.15 * r)
    return TableCuboidsOptions(n_boxes_min=3, n_boxes_max=6, size_min_m=0.08 * r, size_max_m=0.33 * r,
                               height_min_m=0.08 * r, height_max_m=0.58 * r, r_min_m=0.25 * r, r_max_m=0.7 * r,
                               keepout_radius_m=0.17 * r)


def scene_options_json(options: SceneOptions) -> dict[str, Any]:
    """``options`` as scenes.json holds them."""
    kind = next(k for k, cls in KINDS.items() if isinstance(options, cls))
    return {"kind": kind, **{f.name: getattr(options, f.name) for f in fields(options)}}


def scene_options_from_json(raw: Any, defaults: SceneOptions, where: str = "scenes.json") -> SceneOptions:
    """Options from a scenes.json object over ``defaults``; InvalidWorkspaceError names what was expected."""
    if not isinstance(raw, dict) or raw.get("kind") not in KINDS:
        raise InvalidWorkspaceError(f"{where}: expected an object with \"kind\": one of {', '.join(KINDS)}")
    cls = KINDS[raw["kind"]]
    if not isinstance(defaults, cls):
        defaults = cls()
    allowed = {f.name for f in fields(cls)}
    unknown = sorted(set(raw) - allowed - {"kind", *EXTRA_FIELDS})
    if unknown:
        raise InvalidWorkspaceError(f"{where}: unknown fields {', '.join(unknown)}; expected some of "
                                    f"{', '.join(sorted(allowed | set(EXTRA_FIELDS)))}")
    values = {f.name: raw.get(f.name, getattr(defaults, f.name)) for f in fields(cls)}
    try:
        return cls(**values)
    except TypeError as error:
        raise InvalidWorkspaceError(f"{where}: {error}") from None


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def robot_scenes_from_json(raw: Any, defaults: SceneOptions, where: str) -> RobotScenes:
    """A scenes.json object (None: no file) over ``defaults``; InvalidWorkspaceError names the file and field."""
    if raw is None:
        return RobotScenes(defaults, {}, None, DEFAULT_QUERY_MIN_L1_RAD, DEFAULT_MODEL_KERNELS, Path(where))
    options = scene_options_from_json(raw, defaults, where)
    geometry = raw.get(FAMILY_GEOMETRY, {})
    allowed = {f.name for f in fields(ArmGeometry)}
    if not isinstance(geometry, dict) or set(geometry) - allowed or not all(
            _number(v) and v >= 0 for v in geometry.values()):
        raise InvalidWorkspaceError(f"{where}: {FAMILY_GEOMETRY} must be an object with non-negative numbers for "
                                    f"some of {', '.join(sorted(allowed))}; got {geometry!r}")
    families = raw.get(FAMILIES)
    if families is not None and (not isinstance(families, list) or not families or not all(
            isinstance(f, str) and f for f in families) or len(set(families)) != len(families)):
        raise InvalidWorkspaceError(f"{where}: {FAMILIES} must be a non-empty list of distinct scene family names; "
                                    f"got {families!r}")
    min_l1 = raw.get(QUERY_MIN_L1, DEFAULT_QUERY_MIN_L1_RAD)
    if not _number(min_l1) or min_l1 <= 0:
        raise InvalidWorkspaceError(f"{where}: {QUERY_MIN_L1} must be a finite number > 0 (rad); got {min_l1!r}")
    kernels = raw.get(MODEL_KERNELS, DEFAULT_MODEL_KERNELS)
    if isinstance(kernels, bool) or not isinstance(kernels, int) or kernels < 1:
        raise InvalidWorkspaceError(f"{where}: {MODEL_KERNELS} must be an integer >= 1; got {kernels!r}")
    return RobotScenes(options, {k: float(v) for k, v in geometry.items()},
                       None if families is None else tuple(families), float(min_l1), kernels, Path(where))


@functools.lru_cache(maxsize=64)
def _load(robot: RobotModel, path: Path, text: bytes | None) -> RobotScenes:
    """The robot's RobotScenes, once per loaded robot model and content of its scenes.json (None: no file)."""
    raw = None
    if text is not None:
        try:
            raw = json.loads(text)
        except ValueError as error:
            raise InvalidWorkspaceError(f"{path}: cannot read ({error}); expected a JSON object") from None
    return robot_scenes_from_json(raw, default_scene_options(robot.workspace_dim, reach_m(robot.parsed)), str(path))


def robot_scenes(robot_name: str) -> RobotScenes:
    """The scene data of a robot of the model stores (UnknownRobotError lists the robots)."""
    if not isinstance(robot_name, str):
        raise UnknownRobotError(robot_name, available_robot_names())
    path = Path(robot_folder(robot_name)) / SCENES_FILE
    robot = load_robot(robot_name)
    try:
        text = path.read_bytes() if path.is_file() else None
    except OSError as error:
        raise InvalidWorkspaceError(f"{path}: cannot read ({error}); expected a JSON object") from None
    return _load(robot, path, text)


def scene_options_for(robot_name: str) -> SceneOptions:
    """The random-scene options of a robot of the model stores: its scenes.json over defaults scaled to its
    reach; UnknownRobotError lists the robots."""
    return robot_scenes(robot_name).options


def query_min_l1_rad(robot_name: str, passages: bool = False) -> float:
    """Σ|goal - start| (rad) a far-apart query in the robot's random scenes must reach: its scenes.json's
    ``query_min_l1_rad``, else DEFAULT_QUERY_MIN_L1_RAD; with ``passages``, a query between the regions of a
    narrow-passage family: PASSAGE_QUERY_SHARE of that. The one rule of the service's random scenes and the
    benchmarks."""
    distance = robot_scenes(robot_name).query_min_l1_rad
    return PASSAGE_QUERY_SHARE * distance if passages else distance


def model_kernels(robot_name: str) -> int:
    """The RBF kernel count of the robot's model: its scenes.json's ``model_kernels``, else 64."""
    return robot_scenes(robot_name).model_kernels


@functools.lru_cache(maxsize=64)
def _derived_geometry(robot: RobotModel, keepout_radius_m: float) -> ArmGeometry:
    """ArmGeometry.of_robot, once per loaded robot model (a model whose files change is a new object)."""
    return ArmGeometry.of_robot(robot, keepout_radius_m)


def robot_family_geometry(robot_name: str) -> ArmGeometry | None:
    """What the table families are sized from: scenes.json's ``family_geometry`` over ArmGeometry.of_robot
    (derived only where a field is missing); None for a robot without table scenes (a planar arm)."""
    scenes = robot_scenes(robot_name)
    if not isinstance(scenes.options, TableCuboidsOptions):
        return None
    names = [f.name for f in fields(ArmGeometry)]
    if all(name in scenes.family_geometry for name in names):
        return ArmGeometry(**scenes.family_geometry)
    derived = _derived_geometry(load_robot(robot_name), scenes.options.keepout_radius_m)
    return ArmGeometry(**{name: float(scenes.family_geometry.get(name, getattr(derived, name))) for name in names})


def random_workspace(robot_name: str, seed: int) -> Workspace:
    """A random scene for ``robot_name`` with its scene options (circles for a planar arm, else cuboids)."""
    opts = scene_options_for(robot_name)
    if isinstance(opts, CirclesSceneOptions):
        return random_circles(seed, opts)
    return random_table_cuboids(seed, opts)
