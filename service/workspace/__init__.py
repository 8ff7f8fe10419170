"""Obstacle workspaces: primitives with exact signed distances, point clouds, and seeded random scenes."""

from service.workspace.families import (
    SCENE_FAMILIES,
    FamilyScene,
    UnknownSceneFamilyError,
    family_names,
    family_scene,
    family_workspace,
    parse_families,
    tool_points,
)
from service.workspace.generators import (
    CirclesSceneOptions,
    TableCuboidsOptions,
    random_circles,
    random_table_cuboids,
)
from service.workspace.primitives import (
    COORDINATE_LIMIT_M,
    Box,
    Circle,
    Cylinder,
    Primitive,
    Sphere,
    primitive_from_dict,
    signed_distance_to_primitives,
)
from service.workspace.robot_scenes import random_workspace, scene_options_for
from service.workspace.workspace import MAX_POINTS, Workspace

__all__ = [
    "COORDINATE_LIMIT_M",
    "MAX_POINTS",
    "SCENE_FAMILIES",
    "Box",
    "Circle",
    "CirclesSceneOptions",
    "Cylinder",
    "FamilyScene",
    "Primitive",
    "Sphere",
    "TableCuboidsOptions",
    "UnknownSceneFamilyError",
    "Workspace",
    "family_names",
    "family_scene",
    "family_workspace",
    "parse_families",
    "primitive_from_dict",
    "random_circles",
    "random_table_cuboids",
    "random_workspace",
    "scene_options_for",
    "signed_distance_to_primitives",
    "tool_points",
]
