"""A request's ``goal_pose`` as a goal set: IK (``service.planner.pose_goal``) in the borrowed scene, or the status
that says why there is none (``pose_unreachable``, ``goal_in_collision``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from service.app.requests import PoseGoalSpec
from service.planner.pose_goal import PoseGoalSet, pose_goal_set
from service.planner.result import PlanResult, PlanStatus, failed_plan
from service.planner.scene import PlanningScene
from service.planner.stages import Stage, StageTimings
from service.robots.inverse_kinematics import InvalidPoseTargetError, PoseTarget, link_index


@dataclass(frozen=True)
class ResolvedPoseGoal:
    """``goals`` (G, dof) rad to plan to, or ``failed`` (the outcome without them); ``goal_set`` for the message."""

    goals: np.ndarray | None
    failed: PlanResult | None
    goal_set: PoseGoalSet


def pose_target(scene: PlanningScene, spec: PoseGoalSpec) -> PoseTarget:
    """The library's target for ``spec`` (link checked against the robot: InvalidPoseTargetError names it)."""
    robot = scene.robot
    link = spec.link or robot.link_names[-1]
    link_index(robot, link)
    if robot.workspace_dim == 3 and len(spec.position) != 3:
        raise InvalidPoseTargetError(f"goal_pose.position: expected 3 values (x, y, z) m for robot {robot.name!r}; "
                                     f"got {len(spec.position)}")
    position = tuple(spec.position) + (0.0,) * (3 - len(spec.position))
    orientation = None
    if spec.orientation_xyzw is not None:
        quaternion = np.asarray(spec.orientation_xyzw, dtype=float)
        orientation = tuple((quaternion / np.linalg.norm(quaternion)).tolist())
    return PoseTarget(link, position, orientation, spec.position_tolerance_m, spec.orientation_tolerance_rad)


def resolve_pose_goal(scene: PlanningScene, spec: PoseGoalSpec, start) -> ResolvedPoseGoal:
    """Solve ``spec`` from ``start`` (validated: InvalidConfigurationError) in ``scene``."""
    robot = scene.robot
    start_q = robot.validate_configuration(start, "start")
    goal_set = pose_goal_set(scene, pose_target(scene, spec), start_q)
    if len(goal_set.configurations):
        return ResolvedPoseGoal(goal_set.configurations, None, goal_set)
    status, why = ((PlanStatus.GOAL_IN_COLLISION, "every IK solution collides (FCL)") if goal_set.converged else
                   (PlanStatus.POSE_UNREACHABLE, "no IK solution within the tolerances"))
    failed = failed_plan(status, Stage.IK, robot.dof, f"{why}; {goal_set.summary()}",
                         StageTimings(ik=round(goal_set.ms, 4)))
    return ResolvedPoseGoal(None, failed, goal_set)
