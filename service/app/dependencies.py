"""``Annotated`` dependencies that hand routes the state built once at start-up."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from service.app.state import ServiceState
from service.robots import RobotModel


def service_state(request: Request) -> ServiceState:
    """The ServiceState built by the app's lifespan. The planning routes call this directly: resolving it as a
    dependency costs FastAPI's dependency machinery on every plan."""
    return request.app.state.service


async def get_state(request: Request) -> ServiceState:
    """The ServiceState built by the app's lifespan (``StateDep``)."""
    return service_state(request)


StateDep = Annotated[ServiceState, Depends(get_state)]


async def get_robots(state: StateDep) -> dict[str, RobotModel]:
    """Every loaded robot by name, in registry order."""
    return state.robots


RobotsDep = Annotated[dict[str, RobotModel], Depends(get_robots)]


async def get_robot(name: str, state: StateDep) -> RobotModel:
    """The robot named in the path; UnknownRobotError (→ 404) lists the valid names."""
    return state.robot(name)


RobotDep = Annotated[RobotModel, Depends(get_robot)]
