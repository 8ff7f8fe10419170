"""Pydantic response models of the HTTP API."""

from __future__ import annotations

from dataclasses import fields
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field

from service.planner.stages import Stage, StageTimings

Pair = Annotated[list[float], Field(min_length=2, max_length=2)]
Triple = Annotated[list[float], Field(min_length=3, max_length=3)]
"""Fixed-length float lists (not tuples: a tuple's ``prefixItems`` schema trips OpenAPI 3.0-era validators)."""


class ErrorResponse(BaseModel):
    """Every error answer (401, 404, 413, 415, 503; 422 adds ``errors``): a readable detail naming what was
    expected."""

    detail: str = Field(description="What was wrong and what was expected.")


class ValidationErrorItem(BaseModel):
    """One pydantic error of a malformed body or parameter (the input itself is not echoed)."""

    loc: list[str | int] = Field(description="Where: 'body', 'query' or 'path', then field names and indices.")
    msg: str
    type: str


class ValidationErrorResponse(ErrorResponse):
    """422: ``detail`` as for every error (the pydantic errors joined as ``loc: msg; ...``, or the library's own
    message); ``errors`` only when pydantic refused the input."""

    errors: list[ValidationErrorItem] = Field(default_factory=list, description="Present when pydantic refused the "
                                              "input: at most 50 of its errors.")


class HealthResponse(BaseModel):
    """Liveness: the process is up and serving."""

    status: Literal["ok"] = "ok"


class RobotListResponse(BaseModel):
    """Names accepted wherever the API takes a robot."""

    robots: list[str]


class RobotResponse(BaseModel):
    """One robot's joints and limits. Angles in rad, velocities in rad/s, accelerations in rad/s²."""

    name: str
    description: str
    dof: int = Field(ge=1)
    joint_names: list[str]
    joint_types: list[Literal["revolute", "continuous", "prismatic"]]
    joint_limits_rad: list[Pair] = Field(description="[lower, upper] per joint.")
    velocity_limits_rad_s: list[float]
    acceleration_limits_rad_s2: list[float]
    workspace_dim: Literal[2, 3] = Field(description="2: planar (top view); 3: spatial.")
    urdf_sha256: str = Field(description="SHA-256 of the URDF text served at /robots/{name}/urdf.")
    model_version: str | None = Field(description="Version of the served model (sha256 of its manifest.json, 16 "
                                      "hex); null: no model, plans use RRT-Connect.")
    planner: Literal["c2g", "rrtconnect"] = Field(description="How /plan plans for this robot: c2g (learned descent, "
                                                  "RRT-Connect repair) or rrtconnect (no trained model yet).")


class WorkspaceStoreState(BaseModel):
    """Where workspace ids live: ``local`` (each worker its own) or ``redis`` (C2G_REDIS_URL, shared)."""

    backend: Literal["local", "redis"]
    state: Literal["up", "unavailable"] = Field(description="unavailable: Redis did not answer; plans with inline "
                                                "obstacles and ids cached on this worker still work, other ids "
                                                "get 503 with Retry-After.")
    url: str | None = Field(default=None, description="The Redis URL, password redacted.")
    error: str | None = None


class ReadyResponse(BaseModel):
    """Readiness: every model in the store was verified against its manifest and loaded. The shared workspace
    store's state is reported, not required: the service stays ready while Redis is down."""

    status: Literal["ready"] = "ready"
    models: dict[str, str] = Field(description="Model version by robot.")
    robots_without_model: list[str]
    workspace_store: WorkspaceStoreState


class ModelInfo(BaseModel):
    """One served model: robot, version and its manifest.json as exported."""

    robot: str
    version: str
    manifest: dict[str, Any]


class ModelListResponse(BaseModel):
    models: list[ModelInfo]
    robots_without_model: list[str] = Field(description="Robots served without a model (RRT-Connect only).")


class WorkspaceResponse(BaseModel):
    """A cached workspace. ``encode_ms``: the encoder's time when it was created (0 without a model)."""

    id: str
    robot: str
    n_points: int
    n_primitives: int
    encode_ms: float
    has_model: bool
    cached: bool = Field(description="True when the same obstacles were already cached (nothing was encoded).")


class TrajectoryResponse(BaseModel):
    """Times (S,) s, positions (S, dof) rad, velocities rad/s, accelerations rad/s² within the joint limits (scaled
    by the options), joints in ``joint_names`` order."""

    method: str
    joint_names: list[str] = Field(default_factory=list)
    duration_s: float
    times_s: list[float]
    positions_rad: list[list[float]]
    velocities_rad_s: list[list[float]]
    accelerations_rad_s2: list[list[float]]


PlanStatusName = Literal["success", "start_in_collision", "goal_in_collision", "no_path", "timeout", "cancelled",
                         "pose_unreachable"]
TimingKey = Literal[tuple(f.name for f in fields(StageTimings))]  # type: ignore[valid-type]
"""The keys of ``timing_ms``: the fields of service.planner.stages.StageTimings."""
StageName = Literal[tuple(stage.value for stage in Stage)]  # type: ignore[valid-type]
"""``failed_stage``: the values of service.planner.stages.Stage."""


class PlanSummary(BaseModel):
    """A plan's outcome without its waypoints (the WebSocket result message)."""

    status: PlanStatusName
    joint_names: list[str] = Field(default_factory=list, description="The robot's joints, in the order of every "
                                   "configuration and trajectory column.")
    planner: str = Field(description="c2g, c2g+roadmap, c2g+rrtconnect, roadmap, rrtconnect or none.")
    times: TrajectoryResponse | None = Field(default=None, description="With options.time_parameterize.")
    length: float = Field(description="Joint-space path length Σ‖Δq‖ (rad).")
    goal_index: int | None
    workspace_id: str
    predicted_cost: float | None = Field(description="Learned cost-to-go f(start, goal) (rad); null without model.")
    timing_ms: dict[TimingKey, float] = Field(description="ms per stage, the stages of this plan only: queue, "
                                              "workspace (lookup or encode), copy_wait (for a free collision-checker "
                                              "copy of the workspace; counts against timeout_ms), ik (a goal_pose), "
                                              "descent, validate, repair, smooth, time_parameterize, first_chunk (a "
                                              "trajectory stream), total.")
    failed_stage: StageName | None = Field(default=None, description="null on success; else the stage the plan "
                                           "ended in: the one that found no path, or the one running when the "
                                           "deadline or a cancel came (screen: the FCL check of start and goals).")
    message: str = ""


class PlanResponse(PlanSummary):
    """``POST /plan``: planning outcomes are 200 with a status; waypoints (T, dof) rad, each edge FCL-checked."""

    waypoints: list[list[float]]
    segment_planners: list[str] = Field(description="Per edge (T - 1): c2g (descent), rrtconnect (repair) or "
                                        "shortcut (a smoothing shortcut across edges of both).")


class StreamedPlanResponse(PlanResponse):
    """The result message of a ``"stream": "trajectory"`` request: ``POST /plan``'s fields (``times`` null: the
    trajectory came in the ``trajectory`` messages; ``waypoints``: the whole certified path, empty on failure)."""

    reached_goal: bool = Field(description="Whether the trajectory messages sent end at the goal.")
    stopped_at: list[float] = Field(description="Where the motion sent ends, at rest (rad): the goal on success, "
                                    "else the end of the last chunk (the start when none was sent).")
    chunks: int = Field(description="Trajectory chunks sent.")
    motion_duration_s: float = Field(description="Time from the motion's start to the end of the last chunk (s).")


class CostResponse(BaseModel):
    costs: list[float] = Field(description="Learned cost-to-go (rad) per (start, goal) pair.")
    workspace_id: str
    model_version: str


class CoverSphereResponse(BaseModel):
    """One sphere of a mesh's cover, in the link frame (m)."""

    center_m: Triple
    radius_m: float


class LinkShapeResponse(BaseModel):
    """One collision shape of a link: ``origin`` (4, 4) its pose in the link frame (m). Capsules and cylinders
    have their axis along the origin's z, of length ``length_m`` (a capsule adds a ``radius_m`` cap at each end);
    boxes have full edge lengths ``size_m``. A mesh is its convex hull, ``vertices_m`` (V, 3) in the shape frame and
    triangles ``faces`` (F, 3), which the exact checker tests, and ``spheres``, the cover the fast checker tests, in
    the link frame. ``source_link`` names the URDF link the geometry belongs to when it rides on ``link``."""

    link: str
    link_index: int
    kind: Literal["capsule", "cylinder", "sphere", "box", "mesh"]
    origin: list[list[float]]
    radius_m: float
    length_m: float
    size_m: Triple
    source_link: str | None = None
    vertices_m: list[Triple] | None = None
    faces: list[list[int]] | None = None  # (F, 3) vertex indices
    spheres: list[CoverSphereResponse] | None = None


class TableResponse(BaseModel):
    """The table the arm stands on: an axis-aligned box in the base frame (m)."""

    center_m: Triple
    size_m: Triple


class RobotGeometryResponse(BaseModel):
    """The collision geometry the planner checks (from the URDF's collision elements), for drawing the robot."""

    name: str
    workspace_dim: Literal[2, 3]
    link_names: list[str]
    shapes: list[LinkShapeResponse]
    table: TableResponse | None


class ForwardKinematicsResponse(BaseModel):
    """Link poses (B, L, 4, 4) in the base frame (m), links in ``link_names`` order."""

    link_names: list[str]
    poses: list[list[list[list[float]]]]


class CheckResponse(BaseModel):
    """Per configuration: True where the robot collides (FCL, exact) with the workspace, the table or itself."""

    in_collision: list[bool] = Field(description="Flags of the first ``checked`` configurations, in order.")
    workspace_id: str
    checked: int = Field(description="How many configurations were checked before timeout_ms (or a disconnect).")
    complete: bool = Field(description="Whether every configuration was checked (checked == len(configurations)).")
    checker: Literal["fcl"] = "fcl"


class RandomSceneResponse(BaseModel):
    """A seeded random scene: its obstacles (a ``workspace`` body for /workspaces or /plan), the cached workspace,
    and a far-apart start and goal (rad) that FCL calls free. A path between them is likely but not guaranteed."""

    robot: str
    seed: int
    obstacles: dict[str, Any] = Field(description="{boxes, spheres} as POST /workspaces takes them.")
    workspace: WorkspaceResponse
    start: list[float]
    goal: list[float]
    min_distance_rad: float = Field(description="Lower bound on Σ|goal - start| the query was drawn with.")


class WorkspacePointsResponse(BaseModel):
    """A cached workspace's obstacle points (N, dim) m, as the model and FCL see them; an even subsample when
    ``n_points`` exceeds the requested maximum."""

    id: str
    robot: str
    n_points: int = Field(description="Points in the workspace (before subsampling).")
    points: list[list[float]]
