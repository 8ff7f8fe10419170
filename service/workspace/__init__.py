"""Obstacle workspaces: primitives with exact signed distances, point clouds, and seeded random scenes."""

from service.workspace.generators import (
    CirclesSceneOptions,
    TableCuboidsOptions,
    random_circles,
    random_table_cuboids,
    random_workspace,
    scene_options_for,
)
from service.workspace.primitives import (
    Box,
    Circle,
    Cylinder,
    Primitive,
    Sphere,
    primitive_from_dict,
    signed_distance_to_primitives,
)
from service.workspace.workspace import MAX_POINTS, Workspace

__all__ = [
    "MAX_POINTS",
    "Box",
    "Circle",
    "CirclesSceneOptions",
    "Cylinder",
    "Primitive",
    "Sphere",
    "TableCuboidsOptions",
    "Workspace",
    "primitive_from_dict",
    "random_circles",
    "random_table_cuboids",
    "random_workspace",
    "scene_options_for",
    "signed_distance_to_primitives",
]
