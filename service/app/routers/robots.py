"""The robots the service plans for: names, joints and limits, URDF."""

from __future__ import annotations

import numpy as np
from fastapi import APIRouter, Response

from service.app.content_type import JSONBodyRoute
from service.app.dependencies import RobotDep, RobotsDep, StateDep
from service.app.requests import ConfigurationsRequest
from service.app.schemas import (
    CoverSphereResponse,
    ForwardKinematicsResponse,
    LinkShapeResponse,
    RobotGeometryResponse,
    RobotListResponse,
    RobotResponse,
    TableResponse,
)
from service.robots import RobotModel

router = APIRouter(prefix="/robots", tags=["robots"], route_class=JSONBodyRoute)  # fk: JSON only (415)

NOT_FOUND = {404: {"description": "Unknown robot; the detail lists the valid names."}}


def robot_response(robot: RobotModel, model_version: str | None) -> RobotResponse:
    """The API view of a RobotModel."""
    return RobotResponse(
        name=robot.name,
        description=robot.settings.description,
        dof=robot.dof,
        joint_names=list(robot.joint_names),
        joint_types=list(robot.joint_types),
        joint_limits_rad=[[float(lo), float(hi)] for lo, hi in robot.joint_limits_rad],
        velocity_limits_rad_s=[float(v) for v in robot.velocity_limits_rad_s],
        acceleration_limits_rad_s2=[float(a) for a in robot.acceleration_limits_rad_s2],
        workspace_dim=robot.workspace_dim,
        urdf_sha256=robot.urdf_sha256,
        model_version=model_version,
        planner="rrtconnect" if model_version is None else "c2g",
    )


@router.get("", summary="List robots")
def list_robots(robots: RobotsDep) -> RobotListResponse:
    """Names of every robot the service can plan for."""
    return RobotListResponse(robots=list(robots))


@router.get("/{name}", summary="Robot joints and limits", responses=NOT_FOUND)
def get_robot(robot: RobotDep, state: StateDep) -> RobotResponse:
    """Joints, limits, workspace dimension and served model version of one robot."""
    return robot_response(robot, state.models.version(robot.name))


@router.get(
    "/{name}/urdf",
    summary="Robot URDF",
    response_class=Response,
    responses={200: {"content": {"application/xml": {}}, "description": "The URDF XML."}, **NOT_FOUND},
)
def get_robot_urdf(robot: RobotDep) -> Response:
    """The URDF the robot model was built from (its SHA-256 is ``urdf_sha256``)."""
    return Response(content=robot.parsed.urdf_text, media_type="application/xml")


@router.get("/{name}/geometry", summary="Robot collision geometry", responses=NOT_FOUND)
def get_robot_geometry(robot: RobotDep) -> RobotGeometryResponse:
    """The primitives the planner checks, per link, and the table: enough to draw the robot at link poses."""
    covers = robot.sphere_covers or (None,) * len(robot.shapes)
    shapes = [LinkShapeResponse(
        link=s.link_name, link_index=s.link_index, kind=s.kind, origin=s.origin.tolist(), radius_m=s.radius_m,
        length_m=s.length_m, size_m=list(s.size_m), source_link=s.source_link,
        vertices_m=None if s.hull_vertices_m is None else np.round(s.hull_vertices_m, 6).tolist(),
        faces=None if s.hull_faces is None else s.hull_faces.tolist(),
        spheres=None if cover is None else [CoverSphereResponse(center_m=c.tolist(), radius_m=float(r))
                                            for c, r in zip(cover.centres_m, cover.radii_m, strict=True)])
        for s, cover in zip(robot.shapes, covers, strict=True)]
    table = robot.table
    return RobotGeometryResponse(
        name=robot.name, workspace_dim=robot.workspace_dim, link_names=list(robot.link_names), shapes=shapes,
        table=None if table is None else TableResponse(center_m=list(table.center_m), size_m=list(table.size_m)))


@router.post("/{name}/fk", summary="Forward kinematics", responses={**NOT_FOUND, 422: {
    "description": "Wrong joint count, a value outside the limits, or NaN/inf: the detail names it."}})
def post_forward_kinematics(body: ConfigurationsRequest, robot: RobotDep) -> ForwardKinematicsResponse:
    """Link poses (B, L, 4, 4) in the base frame (m) for configurations (B, dof) rad: the planner's own FK."""
    poses = robot.forward_kinematics(body.configurations)
    return ForwardKinematicsResponse(link_names=list(robot.link_names), poses=poses.round(6).tolist())
