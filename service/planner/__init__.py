"""The planner: learned c2g descent, FCL validation, RRT-Connect repair, shortcutting, time parameterisation."""

from service.planner.options import DescentOptions, InvalidPlanOptionsError, PlanOptions, ShortcutOptions
from service.planner.planner import Planner, plan
from service.planner.result import PlannerName, PlanResult, PlanStatus, Trajectory, path_length_rad
from service.planner.scene import PlanningScene
from service.planner.stages import Stage, StageTimings

__all__ = ["DescentOptions", "InvalidPlanOptionsError", "PlanOptions", "PlanResult", "PlanStatus", "Planner",
           "PlannerName", "PlanningScene", "ShortcutOptions", "Stage", "StageTimings", "Trajectory",
           "path_length_rad", "plan"]
