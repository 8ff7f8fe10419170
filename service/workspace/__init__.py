"""Obstacle workspaces: primitives with exact signed distances, and point clouds (scene generation is
service.scenes)."""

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
from service.workspace.workspace import MAX_POINTS, Workspace

__all__ = [
    "COORDINATE_LIMIT_M",
    "MAX_POINTS",
    "Box",
    "Circle",
    "Cylinder",
    "Primitive",
    "Sphere",
    "Workspace",
    "primitive_from_dict",
    "signed_distance_to_primitives",
]
