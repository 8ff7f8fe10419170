"""Robot models: URDF loading, joint limits, collision primitives and batched forward kinematics."""

from service.robots.geometry import LinkShape
from service.robots.model import RobotModel, build_robot_model
from service.robots.registry import (
    SHIPPED_MODEL_STORE,
    RobotStoreError,
    available_robot_names,
    default_stores,
    load_robot,
    load_robot_folder,
    parse_stores,
    robot_folder,
    robot_folders,
)

BUILTIN_ROBOT_NAMES = ("planar2", "arm3", "gen3")
"""The robots shipped in the model store (each with a trained model)."""

__all__ = ["BUILTIN_ROBOT_NAMES", "SHIPPED_MODEL_STORE", "LinkShape", "RobotModel", "RobotStoreError",
           "available_robot_names", "build_robot_model", "default_stores", "load_robot", "load_robot_folder",
           "parse_stores", "robot_folder", "robot_folders"]
