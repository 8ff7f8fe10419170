"""Typed results of the c2g API. Radians, metres, seconds; times in ms where named so."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any


@dataclass(frozen=True)
class RobotInfo:
    name: str
    dof: int
    joint_names: list[str]
    joint_limits_rad: list[tuple[float, float]]
    velocity_limits_rad_s: list[float]
    workspace_dim: int
    model_version: str | None

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> RobotInfo:
        return cls(raw["name"], raw["dof"], raw["joint_names"], [tuple(limit) for limit in raw["joint_limits_rad"]],
                   raw["velocity_limits_rad_s"], raw["workspace_dim"], raw.get("model_version"))


@dataclass(frozen=True)
class WorkspaceInfo:
    """A cached workspace on the server; pass it (or its ``id``) to ``plan`` and ``cost``."""

    id: str
    robot: str
    n_points: int
    n_primitives: int
    encode_ms: float
    has_model: bool
    cached: bool

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> WorkspaceInfo:
        return cls(raw["id"], raw["robot"], raw["n_points"], raw["n_primitives"], raw["encode_ms"],
                   raw["has_model"], raw["cached"])


@dataclass(frozen=True)
class RandomScene:
    """A seeded random scene (``POST /scenes/random``): its obstacles (a workspace body: {"boxes"}, {"spheres"},
    {"cylinders"}), the cached workspace, and a free start and goal (rad) far apart; a path between them is likely,
    not guaranteed."""

    robot: str
    seed: int
    obstacles: dict[str, Any]
    workspace: WorkspaceInfo
    start: list[float]
    goal: list[float]

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> RandomScene:
        return cls(raw["robot"], raw["seed"], raw["obstacles"], WorkspaceInfo.from_json(raw["workspace"]),
                   raw["start"], raw["goal"])


@dataclass(frozen=True)
class Trajectory:
    """Time-parameterised path: times_s (S,), positions_rad (S, dof), velocities, accelerations."""

    method: str
    duration_s: float
    times_s: list[float]
    positions_rad: list[list[float]]
    velocities_rad_s: list[list[float]]
    accelerations_rad_s2: list[list[float]]

    @classmethod
    def from_json(cls, raw: dict[str, Any] | None) -> Trajectory | None:
        if raw is None:
            return None
        return cls(raw["method"], raw["duration_s"], raw["times_s"], raw["positions_rad"], raw["velocities_rad_s"],
                   raw["accelerations_rad_s2"])


@dataclass(frozen=True)
class Waypoint:
    """One streamed path row: ``seq`` from 0, ``q`` (dof,) rad; the motion to it passed the server's FCL check."""

    request_id: str
    seq: int
    q: list[float]


@dataclass(frozen=True)
class StageTimings:
    """The server's time per stage (ms); None: the stage was not part of this plan. The fields are the server's
    (``service.planner.stages.StageTimings``, pinned by tests/clients/test_models.py)."""

    queue: float | None = None  # waiting for a planning slot
    workspace: float | None = None  # workspace lookup, or building and encoding inline obstacles
    copy_wait: float | None = None  # waiting for a free collision-checker copy of the workspace
    ik: float | None = None  # a pose goal's IK
    encode: float | None = None
    scene: float | None = None
    descent: float | None = None
    validate: float | None = None
    repair: float | None = None
    smooth: float | None = None
    time_parameterize: float | None = None
    first_chunk: float | None = None  # a trajectory stream: when its first chunk went out
    total: float | None = None  # from the request's arrival to the answer

    @classmethod
    def from_json(cls, raw: dict[str, float]) -> StageTimings:
        """``timing_ms`` of an answer (keys this client does not know are left out)."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in raw.items() if k in names})

    def as_dict(self) -> dict[str, float]:
        """The stages present, as the answer's ``timing_ms``."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}


@dataclass(frozen=True)
class PlanResult:
    """A plan's outcome: ``status`` (success, start_in_collision, goal_in_collision, no_path, timeout,
    cancelled, pose_unreachable), ``planner``, ``waypoints`` (T, dof) rad, ``length`` rad, ``timing_ms`` by stage,
    ``failed_stage`` (None on success: the stage a failed plan ended in, e.g. "descent", "repair", "validate")."""

    status: str
    planner: str
    waypoints: list[list[float]]
    length: float
    goal_index: int | None
    workspace_id: str
    predicted_cost: float | None
    timing_ms: StageTimings
    message: str = ""
    times: Trajectory | None = None
    segment_planners: list[str] = field(default_factory=list)
    request_id: str | None = None
    failed_stage: str | None = None

    @property
    def success(self) -> bool:
        return self.status == "success"

    @classmethod
    def from_json(cls, raw: dict[str, Any], waypoints: list[list[float]] | None = None) -> PlanResult:
        return cls(raw["status"], raw["planner"], raw["waypoints"] if waypoints is None else waypoints,
                   raw["length"], raw["goal_index"], raw["workspace_id"], raw["predicted_cost"],
                   StageTimings.from_json(raw["timing_ms"]), raw.get("message", ""),
                   Trajectory.from_json(raw.get("times")), raw.get("segment_planners", []), raw.get("request_id"),
                   raw.get("failed_stage"))
