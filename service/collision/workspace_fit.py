"""Check that a workspace matches the robot it is checked against."""

from __future__ import annotations

from service.errors import InvalidWorkspaceError
from service.robots import RobotModel
from service.workspace import Workspace


def check_workspace_fits(robot: RobotModel, workspace: Workspace) -> None:
    """Raise InvalidWorkspaceError unless the workspace's dimension is the robot's (2 for planar2)."""
    if workspace.dim != robot.workspace_dim:
        raise InvalidWorkspaceError(
            f"robot {robot.name!r} plans in a {robot.workspace_dim}-D workspace; got a {workspace.dim}-D "
            f"workspace (expected points of shape (N, {robot.workspace_dim}))")
