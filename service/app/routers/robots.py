"""The robots the service plans for: names, joints and limits, URDF."""

from __future__ import annotations

from fastapi import APIRouter, Response

from service.app.dependencies import RobotDep, RobotsDep, StateDep
from service.app.schemas import RobotListResponse, RobotResponse
from service.robots import RobotModel

router = APIRouter(prefix="/robots", tags=["robots"])

NOT_FOUND = {404: {"description": "Unknown robot; the detail lists the valid names."}}


def robot_response(robot: RobotModel, model_version: str | None) -> RobotResponse:
    """The API view of a RobotModel."""
    return RobotResponse(
        name=robot.name,
        description=robot.settings.description,
        dof=robot.dof,
        joint_names=list(robot.joint_names),
        joint_types=list(robot.joint_types),
        joint_limits_rad=[(float(lo), float(hi)) for lo, hi in robot.joint_limits_rad],
        velocity_limits_rad_s=[float(v) for v in robot.velocity_limits_rad_s],
        acceleration_limits_rad_s2=[float(a) for a in robot.acceleration_limits_rad_s2],
        workspace_dim=robot.workspace_dim,
        urdf_sha256=robot.urdf_sha256,
        model_version=model_version,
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
