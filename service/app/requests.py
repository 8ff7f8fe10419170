"""Pydantic request models of the HTTP and WebSocket API: strict types, finite numbers, no unknown fields.

Shapes that depend on the robot (joint count, point dimension) are checked by the library, whose errors name
the expected lengths; these models reject what no robot accepts (NaN/inf, strings for numbers, empty lists).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, ClassVar, Literal, Self

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from service.errors import InvalidPrimitiveError
from service.planner.options import JOIN_MODES, PlanOptions
from service.workspace import COORDINATE_LIMIT_M, Primitive
from service.workspace.primitives import primitive_from_api

MAX_JOINTS = 64
"""Longest accepted configuration (no arm has more joints)."""
MAX_GOALS = 1_000
"""Most goal configurations in one plan request (``goals``)."""
MAX_CHECK_CONFIGURATIONS = 10_000
"""Most configurations in one ``POST /check`` (they are checked within its ``timeout_ms``)."""
MAX_DEPTH_PIXELS = 1280 * 1024
"""Largest depth image (width * height): 1.3 megapixels, above every common depth camera's native resolution."""
MAX_PRIMITIVES = 256
"""Most primitives (boxes, spheres and cylinders together) in one workspace."""
UNIT_QUATERNION_TOLERANCE = 1e-3
"""How far from 1 a pose goal's quaternion norm may be (it is normalised)."""

_EXAMPLE = {"robot": "planar2", "workspace": {"spheres": [{"center": [0.7, 0.7], "radius": 0.1}]}}
"""The start of the requests' OpenAPI examples (a planar2 scene that plans in tens of milliseconds)."""

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Coordinate = Annotated[float, Field(ge=-COORDINATE_LIMIT_M, le=COORDINATE_LIMIT_M, allow_inf_nan=False,
                                    description=f"m, within ±{COORDINATE_LIMIT_M:g} of the robot base")]
Length = Annotated[float, Field(gt=0, le=2 * COORDINATE_LIMIT_M, allow_inf_nan=False,
                                description=f"m, at most {2 * COORDINATE_LIMIT_M:g}")]
Angle = Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False, description="rad")]
Point = Annotated[list[Coordinate], Field(min_length=1)]  # the length (2 or 3) is checked by the workspace
Configuration = Annotated[list[Finite], Field(min_length=1, max_length=MAX_JOINTS,
                                              description="Joint values (rad), one per joint.")]


class StrictModel(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)


class ObstacleSpec(StrictModel):
    """One item of a workspace's primitive list ``api_key``: the API form of a ``service.workspace`` primitive.

    Validation builds the primitive, so what the domain refuses (a shape reaching past ±1000 m) is a 422 at the
    item's location."""

    api_key: ClassVar[str]

    def primitive(self) -> Primitive:
        """The domain primitive (Box, Sphere, Cylinder or Circle: a sphere with a 2-D centre)."""
        return primitive_from_api(self.api_key, self.model_dump())

    @model_validator(mode="after")
    def _a_valid_primitive(self) -> Self:
        try:
            self.primitive()
        except InvalidPrimitiveError as error:
            raise ValueError(str(error)) from None
        return self


class BoxSpec(ObstacleSpec):
    """An axis-aligned box (rotated by ``yaw`` rad about z): centre and full edge lengths in m."""

    api_key: ClassVar[str] = "boxes"
    center: Annotated[list[Coordinate], Field(min_length=3, max_length=3)]
    size: Annotated[list[Length], Field(min_length=3, max_length=3)]
    yaw: Angle = 0.0


class SphereSpec(ObstacleSpec):
    """A sphere (3-D robots) or a circle (planar robots: a 2-D centre), in m."""

    api_key: ClassVar[str] = "spheres"
    center: Annotated[list[Coordinate], Field(min_length=2, max_length=3)]
    radius: Annotated[Length, Field(le=COORDINATE_LIMIT_M)]


class CylinderSpec(ObstacleSpec):
    """A cylinder with its axis along z (3-D robots): centre, radius and full height in m."""

    api_key: ClassVar[str] = "cylinders"
    center: Annotated[list[Coordinate], Field(min_length=3, max_length=3)]
    radius: Annotated[Length, Field(le=COORDINATE_LIMIT_M)]
    height: Length


OBSTACLE_SPECS: dict[str, type[ObstacleSpec]] = {spec.api_key: spec for spec in (BoxSpec, SphereSpec, CylinderSpec)}
"""The primitive lists a workspace takes, by field name, in the order their primitives are sampled."""
PRIMITIVES_FORM = "/".join(OBSTACLE_SPECS)
"""The name of the primitives' workspace form in messages: boxes/spheres/cylinders."""


class DepthImageSpec(StrictModel):
    """A pinhole depth image (OpenCV convention: x right, y down, z forward), back-projected to points.

    ``depth_m`` (height * width,) row-major, metres along the optical axis; values <= 0 mean no return.
    ``camera_pose`` (4, 4): base-from-camera transform. At most MAX_DEPTH_PIXELS (1280 * 1024) pixels.
    """

    width: Annotated[int, Field(ge=1, le=4096)]
    height: Annotated[int, Field(ge=1, le=4096)]
    depth_m: Annotated[list[Annotated[float, Field(le=COORDINATE_LIMIT_M, allow_inf_nan=False)]],
                       Field(min_length=1, max_length=MAX_DEPTH_PIXELS)]
    fx: Positive
    fy: Positive
    cx: Finite
    cy: Finite
    camera_pose: Annotated[list[Annotated[list[Coordinate], Field(min_length=4, max_length=4)]],
                           Field(min_length=4, max_length=4)]

    @model_validator(mode="after")
    def _sizes_agree(self) -> Self:
        if self.width * self.height > MAX_DEPTH_PIXELS:
            raise ValueError(f"the depth image has {self.width} * {self.height} = {self.width * self.height} "
                             f"pixels; expected at most {MAX_DEPTH_PIXELS} (1280 * 1024)")
        if len(self.depth_m) != self.width * self.height:
            raise ValueError(f"depth_m has {len(self.depth_m)} values; expected width * height = "
                             f"{self.width} * {self.height} = {self.width * self.height} (row-major)")
        if [round(v, 6) for v in self.camera_pose[3]] != [0.0, 0.0, 0.0, 1.0]:
            raise ValueError(f"camera_pose must be a 4x4 homogeneous transform with last row [0, 0, 0, 1]; "
                             f"got {self.camera_pose[3]}")
        return self


class WorkspaceSpec(StrictModel):
    """Obstacles in one of three forms: ``points`` (N, 3) m (planar robots: (N, 2) or (N, 3)), primitives
    (``boxes``, ``spheres``, ``cylinders``: the lists of OBSTACLE_SPECS, any of them), or a ``depth_image``
    (optionally with ``filter_self`` at ``config``)."""

    points: Annotated[list[Point], Field(min_length=1)] | None = None
    boxes: Annotated[list[BoxSpec], Field(max_length=MAX_PRIMITIVES)] | None = None
    spheres: Annotated[list[SphereSpec], Field(max_length=MAX_PRIMITIVES)] | None = None
    cylinders: Annotated[list[CylinderSpec], Field(max_length=MAX_PRIMITIVES)] | None = None
    depth_image: DepthImageSpec | None = None
    filter_self: bool = False
    config: Configuration | None = Field(default=None, description="Robot configuration (rad) for filter_self.")

    def forms(self) -> list[str]:
        forms = []
        if self.points is not None:
            forms.append("points")
        if any(getattr(self, key) is not None for key in OBSTACLE_SPECS):
            forms.append(PRIMITIVES_FORM)
        if self.depth_image is not None:
            forms.append("depth_image")
        return forms

    @model_validator(mode="after")
    def _one_form(self) -> Self:
        if getattr(self, "id", None) is not None:
            return self
        forms = self.forms()
        if len(forms) != 1:
            raise ValueError(f"give exactly one workspace form: points, {PRIMITIVES_FORM} or depth_image; got "
                             f"{', '.join(forms) or 'none'}")
        given = {key: getattr(self, key) for key in OBSTACLE_SPECS if getattr(self, key) is not None}
        if forms == [PRIMITIVES_FORM] and not any(given.values()):
            verb = {1: "is", 2: "are both"}.get(len(given), "are all")
            raise ValueError(f"{' and '.join(given)} {verb} empty; expected at least one obstacle")
        if sum(len(items) for items in given.values()) > MAX_PRIMITIVES:
            raise ValueError(f"{' and '.join(f'{len(items)} {key}' for key, items in given.items())}; expected at "
                             f"most {MAX_PRIMITIVES} together")
        if self.filter_self and (self.depth_image is None or self.config is None):
            raise ValueError("filter_self needs a depth_image and the robot's config (rad) at capture time")
        return self


class WorkspaceCreate(WorkspaceSpec):
    """``POST /workspaces``: a robot name and its obstacles."""

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"robot": "planar2", **_EXAMPLE["workspace"]},
        {"robot": "gen3", "boxes": [{"center": [0.5, 0.0, 0.2], "size": [0.1, 0.1, 0.4], "yaw": 0.0}],
         "cylinders": [{"center": [0.3, 0.4, 0.3], "radius": 0.05, "height": 0.6}]}]})

    robot: str = Field(min_length=1)


class WorkspaceRef(WorkspaceSpec):
    """A cached workspace ``{"id"}`` or obstacles given inline (cached too: the same cloud gives the same id)."""

    id: str | None = Field(default=None, min_length=1, max_length=64)

    @model_validator(mode="after")
    def _id_alone(self) -> Self:
        if self.id is not None and self.forms():
            raise ValueError(f"give either a workspace id or obstacles, not both; got id and {', '.join(self.forms())}")
        return self


Fraction = Annotated[float, Field(gt=0, le=1, allow_inf_nan=False, description="in (0, 1]")]

PLAN_OPTION_FIELDS: dict[str, tuple[str, ...]] = {
    "timeout_ms": ("timeout_ms",), "fallback": ("fallback",), "smooth": ("smooth",),
    "time_parameterize": ("time_parameterize",), "use_model": ("use_model",),
    "velocity_scaling": ("trajectory", "velocity_scale"), "acceleration_scaling": ("trajectory", "acceleration_scale"),
    "sample_interval_s": ("trajectory", "sample_interval_s"), "joins": ("joins",)}
"""Each option of the API → the ``PlanOptions`` attribute it sets (a path into its stage options): the one mapping
that ``PlanOptionsSpec.plan_options`` applies and tests/service/app/test_plan_options.py pins (defaults, bounds)."""
INTERNAL_PLAN_OPTIONS = frozenset({"descent", "validation", "repair", "smoothing"})
"""``PlanOptions`` fields the API does not expose (the service's defaults)."""
_PLANNER_DEFAULTS = PlanOptions()


def _default(option: str):
    """The planner's default of an API option (``PLAN_OPTION_FIELDS``)."""
    value = _PLANNER_DEFAULTS
    for name in PLAN_OPTION_FIELDS[option]:
        value = getattr(value, name)
    return value


class PlanOptionsSpec(StrictModel):
    """Planning options: ``timeout_ms`` for the whole plan, RRT-Connect ``fallback``, ``smooth`` (shortcutting),
    ``time_parameterize`` (times within the joint limits), ``use_model`` (False: RRT-Connect alone); for the
    trajectory, ``velocity_scaling`` and ``acceleration_scaling`` (fractions of the joint limits) and
    ``sample_interval_s`` (a fixed sampling period; null: samples spaced by link motion); for a ``"stream":
    "trajectory"`` request, ``joins``: ``velocity`` (later chunks carry the velocity across, at rest where they
    cannot, with the reason) or ``at_rest`` (every later chunk starts at rest). Defaults are the planner's
    (``PlanOptions``); each field maps to it through ``PLAN_OPTION_FIELDS``."""

    timeout_ms: Positive = _default("timeout_ms")
    fallback: bool = _default("fallback")
    smooth: bool = _default("smooth")
    time_parameterize: bool = _default("time_parameterize")
    use_model: bool = _default("use_model")
    velocity_scaling: Fraction = _default("velocity_scaling")
    acceleration_scaling: Fraction = _default("acceleration_scaling")
    sample_interval_s: Annotated[float, Field(gt=0, le=10, allow_inf_nan=False,
                                              description="s, in (0, 10]")] | None = _default("sample_interval_s")
    joins: Literal[JOIN_MODES] = Field(default=_default("joins"),
                                                  description="trajectory streams: how later chunks join")

    def plan_options(self) -> PlanOptions:
        """These options as the planner's (the fields the API does not expose keep the planner's defaults)."""
        top: dict[str, object] = {}
        stages: dict[str, dict[str, object]] = {}
        for option, path in PLAN_OPTION_FIELDS.items():
            if len(path) == 1:
                top[path[0]] = getattr(self, option)
            else:
                stages.setdefault(path[0], {})[path[1]] = getattr(self, option)
        nested = {stage: replace(getattr(_PLANNER_DEFAULTS, stage), **values) for stage, values in stages.items()}
        return replace(_PLANNER_DEFAULTS, **top, **nested)


class PoseGoalSpec(StrictModel):
    """An end-effector pose goal: ``link`` (default: the robot's last link) at ``position`` (m, base frame; planar
    robots: (x, y) or (x, y, 0)) with, optionally, ``orientation_xyzw`` (a unit quaternion x, y, z, w; omitted:
    position only); ``position_tolerance_m`` and ``orientation_tolerance_rad`` (> 0)."""

    link: str | None = Field(default=None, min_length=1, max_length=256)
    position: Annotated[list[Coordinate], Field(min_length=2, max_length=3)]
    orientation_xyzw: Annotated[list[Finite], Field(min_length=4, max_length=4)] | None = None
    position_tolerance_m: Annotated[float, Field(gt=0, le=0.1, allow_inf_nan=False)] = 1e-3
    orientation_tolerance_rad: Annotated[float, Field(gt=0, le=3.14159, allow_inf_nan=False)] = 1e-2

    @field_validator("orientation_xyzw")
    @classmethod
    def _unit_quaternion(cls, value: list[float] | None) -> list[float] | None:
        if value is not None:
            norm = sum(v * v for v in value) ** 0.5
            if abs(norm - 1.0) > UNIT_QUATERNION_TOLERANCE:
                raise ValueError(f"expected a unit quaternion (x, y, z, w); got norm {norm:.6g} (1 within "
                                 f"{UNIT_QUATERNION_TOLERANCE:g})")
        return value


class PlanRequest(StrictModel):
    """``POST /plan`` (and each WebSocket request, with an optional ``request_id``)."""

    model_config = ConfigDict(json_schema_extra={"examples": [
        {**_EXAMPLE, "start": [0.0, 0.0], "goal": [2.0, -1.0], "options": {"timeout_ms": 500}}]})

    robot: str = Field(min_length=1)
    workspace: WorkspaceRef
    start: Configuration
    goal: Configuration | None = None
    goals: Annotated[list[Configuration], Field(min_length=1, max_length=MAX_GOALS)] | None = None
    goal_pose: PoseGoalSpec | None = None
    options: PlanOptionsSpec = PlanOptionsSpec()

    @model_validator(mode="after")
    def _one_goal_form(self) -> Self:
        if sum(form is not None for form in (self.goal, self.goals, self.goal_pose)) != 1:
            raise ValueError("give exactly one of goal (one configuration) or goals (a list of configurations) or "
                             "goal_pose (an end-effector pose)")
        return self


class StreamPlanRequest(PlanRequest):
    """A WebSocket plan request: ``POST /plan``'s body plus ``request_id`` (echoed in every reply) and ``stream``:
    ``waypoints`` (FCL-certified path rows) or ``trajectory`` (time-parameterised chunks, the first one early)."""

    type: str = "plan"
    request_id: str | None = Field(default=None, max_length=128)
    stream: Literal["waypoints", "trajectory"] = "waypoints"


class CostRequest(StrictModel):
    """``POST /cost``: the learned cost-to-go (rad) of each (start, goal) pair; one start or one goal is paired
    with every row of the other."""

    model_config = ConfigDict(json_schema_extra={"examples": [
        {**_EXAMPLE, "starts": [[0.0, 0.0]], "goals": [[2.0, -1.0], [1.0, 1.0]]}]})

    robot: str = Field(min_length=1)
    workspace: WorkspaceRef
    starts: Annotated[list[Configuration], Field(min_length=1, max_length=100_000)]
    goals: Annotated[list[Configuration], Field(min_length=1, max_length=100_000)]

    @model_validator(mode="after")
    def _pairs(self) -> Self:
        a, b = len(self.starts), len(self.goals)
        if a != b and 1 not in (a, b):
            raise ValueError(f"starts ({a}) and goals ({b}) must have the same length, or one of them length 1")
        return self


class ConfigurationsRequest(StrictModel):
    """``POST /robots/{name}/fk``: configurations (B, dof) rad, B ≤ 10,000."""

    configurations: Annotated[list[Configuration], Field(min_length=1, max_length=10_000)]


class CheckRequest(StrictModel):
    """``POST /check``: FCL collision flags for configurations (B, dof) rad, B ≤ 10,000, in one workspace, checked
    in order until ``timeout_ms`` (the answer then holds the flags of the first ``checked`` configurations)."""

    model_config = ConfigDict(json_schema_extra={"examples": [
        {**_EXAMPLE, "configurations": [[0.0, 0.0], [0.785, 0.0]]}]})

    robot: str = Field(min_length=1)
    workspace: WorkspaceRef
    configurations: Annotated[list[Configuration], Field(min_length=1, max_length=MAX_CHECK_CONFIGURATIONS)]
    timeout_ms: Positive = 1000.0


class RandomSceneRequest(StrictModel):
    """``POST /scenes/random``: a seeded random workspace of the robot's scene family and a far-apart query."""

    robot: str = Field(min_length=1)
    seed: Annotated[int, Field(ge=0, le=2**32 - 1)] = 0
