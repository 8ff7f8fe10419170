"""Robot models: URDF loading, joint limits, collision primitives and batched forward kinematics."""

from service.robots.geometry import LinkShape
from service.robots.model import RobotModel, build_robot_model
from service.robots.registry import BUILTIN_ROBOT_NAMES, available_robot_names, load_robot

__all__ = ["BUILTIN_ROBOT_NAMES", "LinkShape", "RobotModel", "available_robot_names", "build_robot_model",
           "load_robot"]
