"""``Annotated`` dependencies that hand routes the state built once at start-up."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from service.errors import UnknownRobotError
from service.robots import RobotModel


def get_robots(request: Request) -> dict[str, RobotModel]:
    """Every loaded robot by name, in registry order (built by the app's lifespan)."""
    return request.app.state.robots


RobotsDep = Annotated[dict[str, RobotModel], Depends(get_robots)]


def get_robot(name: str, robots: RobotsDep) -> RobotModel:
    """The robot named in the path; UnknownRobotError (→ 404) lists the valid names."""
    try:
        return robots[name]
    except KeyError:
        raise UnknownRobotError(name, tuple(robots)) from None


RobotDep = Annotated[RobotModel, Depends(get_robot)]
