"""Named, seeded scene families: the paper's random scenes and narrow-passage scenes, per robot.

``family_scene(name, robot, seed)`` returns a ``FamilyScene``: the workspace and the regions (primitives in the
workspace frame) where a query's tool point should lie, goals inside or behind the passage and starts elsewhere.
The "random" family is ``random_workspace`` and has no regions (any free configuration will do). Like the random
generators, each family is a pure function of its seed.

Families: random (every robot); circle-gaps (planar arms, sized for planar2's two 0.5 m links: only where the
robot's scenes.json lists it); bookshelf, cage, overhead-bar, tall-gap (every 3-D arm with table scenes, sized from
its family geometry: scenes.json's, derived where it says nothing, see
service.scenes.robot_scenes.robot_family_geometry). Which families a robot has is data: its scenes.json's
``families``, else the defaults of its kind (``default_families``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from service.errors import InvalidWorkspaceError
from service.robots.world import tool_points
from service.scenes import families_planar, families_table
from service.scenes.families_table import ArmGeometry
from service.scenes.generators import CirclesSceneOptions, TableCuboidsOptions, _check_seed
from service.scenes.robot_scenes import random_workspace, robot_family_geometry, robot_scenes
from service.workspace.primitives import Primitive, signed_distance_to_primitives
from service.workspace.workspace import Workspace

__all__ = ["SCENE_FAMILIES", "FamilyScene", "SceneFamily", "UnknownSceneFamilyError", "arm_geometry",
           "checked_families", "default_families", "family_names", "family_scene", "family_workspace", "parse_families"]

N_POINTS = 2048


class UnknownSceneFamilyError(InvalidWorkspaceError):
    """A scene family name that does not exist, or does not apply to the robot; the message lists valid ones."""


@dataclass(frozen=True)
class FamilyScene:
    """workspace; goal_regions / start_regions: primitives (workspace dim) holding a goal's / start's tool point
    (both empty for families without passages: any free configuration)."""

    family: str
    seed: int
    workspace: Workspace
    goal_regions: tuple[Primitive, ...] = ()
    start_regions: tuple[Primitive, ...] = ()

    def tool_in_goal_region(self, robot, q: np.ndarray, batch: int = 65536) -> np.ndarray:
        """(B,) bool: the tool point (last link frame's origin) of ``robot`` at q (B, dof) rad lies in a goal
        region (all False for a family without regions)."""
        inside = np.zeros(len(q), dtype=bool)
        if not self.goal_regions:
            return inside
        for lo in range(0, len(q), batch):
            tips = tool_points(robot, q[lo:lo + batch], self.workspace.dim)
            inside[lo:lo + batch] = self.region_of(tips, self.goal_regions) >= 0
        return inside

    def region_of(self, points: np.ndarray, regions: tuple[Primitive, ...]) -> np.ndarray:
        """Index (M,) of the first region holding each point (M, dim) m, or -1."""
        index = np.full(len(points), -1)
        for k in reversed(range(len(regions))):
            index[signed_distance_to_primitives((regions[k],), points) <= 0.0] = k
        return index


@dataclass(frozen=True)
class SceneFamily:
    """``options``: the scene options class a robot needs for the family (None: any); ``default``: whether a
    robot of that kind has it when its scenes.json lists no ``families``; ``applies_to``: that rule in words."""

    name: str
    options: type | None
    default: bool
    applies_to: str
    description: str
    build: Callable[[str, int], FamilyScene]


def _random(robot: str, seed: int) -> FamilyScene:
    return FamilyScene("random", seed, random_workspace(robot, seed))


def _table(name: str, builder) -> Callable[[str, int], FamilyScene]:
    def build(robot: str, seed: int) -> FamilyScene:
        arm = arm_geometry(robot)
        rng = np.random.default_rng(seed)
        scene = builder(arm, rng)
        base = np.array([[0.0, 0.0, z] for z in np.linspace(0.0, arm.shoulder_z_m + arm.reach_m, 16)])
        if signed_distance_to_primitives(scene.boxes, base).min() < arm.keepout_radius_m:  # a builder bug
            raise InvalidWorkspaceError(f"{name} (seed {seed}) covers the base keep-out of {robot}")
        workspace = Workspace.from_primitives(scene.boxes, n_points=N_POINTS, seed=int(rng.integers(2**63 - 1)))
        return FamilyScene(name, seed, workspace, scene.goal_regions, scene.start_regions)
    return build


def _circle_gaps(robot: str, seed: int) -> FamilyScene:
    rng = np.random.default_rng(seed)
    scene = families_planar.circle_gaps(rng)
    workspace = Workspace.from_primitives(scene.circles, n_points=N_POINTS, seed=int(rng.integers(2**63 - 1)))
    return FamilyScene("circle-gaps", seed, workspace, scene.goal_regions, scene.start_regions)


def arm_geometry(robot: str) -> ArmGeometry:
    """What the table families are sized from: the robot's scenes.json's family geometry, derived where it says
    nothing; InvalidWorkspaceError for a robot without table scenes."""
    geometry = robot_family_geometry(robot)
    if geometry is None:
        raise InvalidWorkspaceError(f"robot {robot!r} has no table scenes (a planar arm); the table families need "
                                    f"a 3-D arm")
    return geometry


_ARMS = "3-D arms with table scenes (arm3, gen3, own arms)"
_TABLE = TableCuboidsOptions
SCENE_FAMILIES: dict[str, SceneFamily] = {f.name: f for f in (
    SceneFamily("random", None, True, "every robot",
                "the paper's random circles (planar2) or cuboids on a table", _random),
    SceneFamily("circle-gaps", CirclesSceneOptions, False, "planar arms whose scenes.json lists it (planar2)",
                "a ring of circle clusters with 2-4 gaps barely wider than a link", _circle_gaps),
    SceneFamily("bookshelf", _TABLE, True, _ARMS, "a shelf unit of 2-3 levels x 1-2 compartments; goals inside",
                _table("bookshelf", families_table.bookshelf)),
    SceneFamily("cage", _TABLE, True, _ARMS, "a box open towards the robot or at the top; goals inside",
                _table("cage", families_table.cage)),
    SceneFamily("overhead-bar", _TABLE, True, _ARMS,
                "a low bar across the table on two posts; goals under and behind it",
                _table("overhead-bar", families_table.overhead_bar)),
    SceneFamily("tall-gap", _TABLE, True, _ARMS,
                "two boxes taller than the arm with a narrow gap; goals behind the gap",
                _table("tall-gap", families_table.tall_gap)),
)}


def _fits(family: SceneFamily, options: CirclesSceneOptions | TableCuboidsOptions) -> bool:
    return family.options is None or isinstance(options, family.options)


def default_families(options: CirclesSceneOptions | TableCuboidsOptions) -> tuple[str, ...]:
    """The families of a robot with scene ``options`` whose scenes.json lists none."""
    return tuple(name for name, family in SCENE_FAMILIES.items() if family.default and _fits(family, options))


def family_names(robot: str) -> tuple[str, ...]:
    """The families of ``robot``: its scenes.json's ``families`` (each checked to exist and fit the robot's
    scenes; InvalidWorkspaceError names the file), else ``default_families``; UnknownRobotError for a robot
    without scenes."""
    scenes = robot_scenes(robot)  # raises UnknownRobotError listing the robots
    if scenes.families is None:
        return default_families(scenes.options)
    return checked_families(scenes.families, scenes.options, str(scenes.path))


def checked_families(names: tuple[str, ...], options: CirclesSceneOptions | TableCuboidsOptions,
                     where: str) -> tuple[str, ...]:
    """``names`` in SCENE_FAMILIES' order, each checked to exist and fit a robot with scene ``options``
    (InvalidWorkspaceError naming ``where``)."""
    for name in names:
        family = SCENE_FAMILIES.get(name)
        if family is None or not _fits(family, options):
            what = (f"unknown scene family {name!r}" if family is None else
                    f"scene family {name!r} applies to {family.applies_to}")
            valid = ", ".join(n for n, f in SCENE_FAMILIES.items() if _fits(f, options))
            raise InvalidWorkspaceError(f"{where}: families: {what}; expected some of: {valid} (the families of "
                                        f"a robot with {type(options).__name__})")
    return tuple(name for name in SCENE_FAMILIES if name in names)


def _family(name: str, robot: str) -> SceneFamily:
    valid = family_names(robot)
    if name not in valid:
        known = "" if name not in SCENE_FAMILIES else f" ({name!r} applies to {SCENE_FAMILIES[name].applies_to})"
        raise UnknownSceneFamilyError(f"unknown scene family {name!r} for robot {robot!r}{known}; expected one of: "
                                      f"{', '.join(valid)}")
    return SCENE_FAMILIES[name]


def family_scene(name: str, robot: str, seed: int) -> FamilyScene:
    """Scene ``seed`` of family ``name`` for ``robot`` (its workspace and query regions)."""
    return _family(name, robot).build(robot, _check_seed(seed))


def family_workspace(name: str, robot: str, seed: int) -> Workspace:
    """The workspace alone of ``family_scene(name, robot, seed)``."""
    return family_scene(name, robot, seed).workspace


def parse_families(text: str, robot: str) -> tuple[str, ...]:
    """"bookshelf,cage" -> ("bookshelf", "cage"), each checked for ``robot``; duplicates and blanks refused."""
    names = tuple(part.strip() for part in str(text).split(","))
    if not names or any(not n for n in names):
        raise UnknownSceneFamilyError(f"expected comma-separated scene family names like "
                                      f"{','.join(family_names(robot)[:2])}; got {text!r}")
    if len(set(names)) != len(names):
        raise UnknownSceneFamilyError(f"scene families must not repeat; got {text!r}")
    for name in names:
        _family(name, robot)
    return names
