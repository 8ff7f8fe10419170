"""The built-in robots, shipped as URDF + settings JSON in ``service/robots/data/``."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from service.errors import UnknownRobotError
from service.robots.model import RobotModel, build_robot_model

ROBOT_DATA_DIR = Path(__file__).resolve().parent / "data"
BUILTIN_ROBOT_NAMES = ("planar2", "arm3", "gen3")


def available_robot_names() -> tuple[str, ...]:
    """Names of the robots that can be loaded."""
    return BUILTIN_ROBOT_NAMES


@cache
def load_robot(name: str) -> RobotModel:
    """The robot called ``name`` (built once, then shared); UnknownRobotError lists the valid names."""
    if name not in BUILTIN_ROBOT_NAMES:
        raise UnknownRobotError(name, BUILTIN_ROBOT_NAMES)
    return build_robot_model(name, ROBOT_DATA_DIR / f"{name}.urdf", ROBOT_DATA_DIR / f"{name}.json")
