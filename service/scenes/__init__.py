"""Scene generation: seeded random scenes, named scene families with narrow passages, every robot's scene data
(its folder's scenes.json) and the scene part of registering a robot. Above service.workspace (the primitives
and workspaces it builds) and service.robots (the robots it reads), below service.collision."""

from service.scenes.families import (
    SCENE_FAMILIES,
    FamilyScene,
    SceneFamily,
    UnknownSceneFamilyError,
    family_names,
    family_scene,
    family_workspace,
    parse_families,
)
from service.scenes.generators import CirclesSceneOptions, TableCuboidsOptions, random_circles, random_table_cuboids
from service.scenes.robot_scenes import (
    RobotScenes,
    model_kernels,
    query_min_l1_rad,
    random_workspace,
    robot_scenes,
    scene_options_for,
)

__all__ = [
    "SCENE_FAMILIES",
    "CirclesSceneOptions",
    "FamilyScene",
    "RobotScenes",
    "SceneFamily",
    "TableCuboidsOptions",
    "UnknownSceneFamilyError",
    "family_names",
    "family_scene",
    "family_workspace",
    "model_kernels",
    "parse_families",
    "query_min_l1_rad",
    "random_circles",
    "random_table_cuboids",
    "random_workspace",
    "robot_scenes",
    "scene_options_for",
]
