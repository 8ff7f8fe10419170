"""Python client of the c2g motion-planning service: ``C2GClient`` (HTTP, and WebSocket streaming)."""

from c2g_client.client import C2GClient
from c2g_client.errors import C2GAPIError, C2GBusyError
from c2g_client.follow import FollowReport, follow, trajectory_request
from c2g_client.models import PlanResult, RandomScene, RobotInfo, StageTimings, Trajectory, Waypoint, WorkspaceInfo

__all__ = [
    "C2GAPIError",
    "C2GBusyError",
    "C2GClient",
    "FollowReport",
    "PlanResult",
    "RandomScene",
    "RobotInfo",
    "StageTimings",
    "Trajectory",
    "Waypoint",
    "WorkspaceInfo",
    "follow",
    "trajectory_request",
]
