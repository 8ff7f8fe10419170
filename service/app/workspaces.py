"""Workspaces from API requests: points, primitives (boxes, spheres, cylinders; circles for planar robots) or a
depth image."""

from __future__ import annotations

import numpy as np

from service.app.depth import back_project, self_filter
from service.app.requests import OBSTACLE_SPECS, WorkspaceSpec
from service.errors import InvalidPointCloudError, InvalidWorkspaceError
from service.robots import RobotModel
from service.workspace import Primitive, Workspace
from service.workspace.primitives import PRIMITIVE_CLASSES, api_primitive_type

PRIMITIVE_POINTS = 2048
"""Surface points sampled from the primitives (seed 0, so the same obstacles give the same cloud)."""


def _check_count(count: int, max_points: int, what: str) -> None:
    if count > max_points:
        raise InvalidPointCloudError(f"{what} has {count} points; expected at most {max_points} (C2G_MAX_POINTS)")


def build_workspace(robot: RobotModel, spec: WorkspaceSpec, max_points: int) -> Workspace:
    """The Workspace a request describes, in ``robot``'s dimension; domain errors name what was expected."""
    dim = robot.workspace_dim
    if spec.points is not None:
        _check_count(len(spec.points), max_points, "the point cloud")
        return Workspace.from_points(spec.points, dim=dim)
    if spec.depth_image is not None:
        return _from_depth(robot, spec, max_points)
    return Workspace.from_primitives(_primitives(robot, spec), n_points=PRIMITIVE_POINTS)


def _primitives(robot: RobotModel, spec: WorkspaceSpec) -> list[Primitive]:
    """The request's primitives, list by list in OBSTACLE_SPECS order, each of the robot's dimension."""
    dim, primitives = robot.workspace_dim, []
    for key in OBSTACLE_SPECS:
        items = getattr(spec, key) or []
        if items and api_primitive_type(key, dim) is None:
            forms = [cls for cls in PRIMITIVE_CLASSES if cls.dim == dim]
            dims = "/".join(sorted({f"{cls.dim}-D" for cls in PRIMITIVE_CLASSES if cls.api_key == key}))
            raise InvalidWorkspaceError(
                f"robot {robot.name!r} plans in {dim}-D: give {' or '.join(cls.api_key for cls in forms)} with "
                f"{dim}-D centres ({', '.join(cls.type_name + 's' for cls in forms)}); {key} are {dims}")
        for i, item in enumerate(items):
            primitive = item.primitive()
            if primitive.dim != dim:
                expected = ("plans in 2-D and expects 2-D centres [x, y]" if dim == 2
                            else "expects 3-D centres [x, y, z]")
                raise InvalidWorkspaceError(f"{key}[{i}].center has {len(item.center)} values; robot {robot.name!r} "
                                            f"{expected} (m)")
            primitives.append(primitive)
    return primitives


def _from_depth(robot: RobotModel, spec: WorkspaceSpec, max_points: int) -> Workspace:
    image = spec.depth_image
    depth = np.asarray(image.depth_m, dtype=np.float64).reshape(image.height, image.width)
    pose = np.asarray(image.camera_pose, dtype=np.float64)
    rotation = pose[:3, :3]
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-4) or np.linalg.det(rotation) < 0:
        raise InvalidWorkspaceError("camera_pose's upper-left 3x3 must be a rotation (orthonormal, det +1)")
    points = back_project(depth, image.fx, image.fy, image.cx, image.cy, pose)
    if spec.filter_self:
        q = robot.validate_configuration(spec.config, "config")
        points = self_filter(robot, points, q)
    if len(points) == 0:
        raise InvalidPointCloudError("the depth image gives no obstacle points (every pixel <= 0 m"
                                     f"{' or on the robot' if spec.filter_self else ''}); expected at least 1")
    if len(points) > max_points:  # a camera's cloud is dense: keep an even subsample
        points = points[np.linspace(0, len(points) - 1, max_points).round().astype(np.intp)]
    return Workspace.from_points(points, dim=robot.workspace_dim)
