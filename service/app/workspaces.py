"""Workspaces from API requests: points, boxes/spheres (circles for planar robots) or a depth image."""

from __future__ import annotations

import numpy as np

from service.app.depth import back_project, self_filter
from service.app.requests import WorkspaceSpec
from service.errors import InvalidPointCloudError, InvalidWorkspaceError
from service.robots import RobotModel
from service.workspace import Box, Circle, Sphere, Workspace

PRIMITIVE_POINTS = 2048
"""Surface points sampled from boxes and spheres (seed 0, so the same obstacles give the same cloud)."""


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


def _primitives(robot: RobotModel, spec: WorkspaceSpec) -> list:
    boxes, spheres = spec.boxes or [], spec.spheres or []
    if robot.workspace_dim == 2:
        if boxes:
            raise InvalidWorkspaceError(f"robot {robot.name!r} plans in 2-D: give spheres with 2-D centres "
                                        f"(circles); boxes are 3-D")
        bad = [i for i, s in enumerate(spheres) if len(s.center) != 2]
        if bad:
            raise InvalidWorkspaceError(f"spheres[{bad[0]}].center has {len(spheres[bad[0]].center)} values; robot "
                                        f"{robot.name!r} plans in 2-D and expects 2-D centres [x, y] (m)")
        return [Circle(tuple(s.center), s.radius) for s in spheres]
    bad = [i for i, s in enumerate(spheres) if len(s.center) != 3]
    if bad:
        raise InvalidWorkspaceError(f"spheres[{bad[0]}].center has {len(spheres[bad[0]].center)} values; robot "
                                    f"{robot.name!r} expects 3-D centres [x, y, z] (m)")
    return [Box(tuple(b.center), tuple(b.size), b.yaw) for b in boxes] + [
        Sphere(tuple(s.center), s.radius) for s in spheres]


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
