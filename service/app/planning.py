"""What ``/workspaces``, ``/plan``, ``/cost`` and ``/plan/stream`` do, in worker threads (never on the event loop)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from service.app.cache import CachedWorkspace, CopyWaitCancelled, CopyWaitTimeout, workspace_id
from service.app.pose_goals import resolve_pose_goal
from service.app.requests import CheckRequest, CostRequest, PlanRequest, WorkspaceRef, WorkspaceSpec
from service.app.schemas import (
    CheckResponse,
    CostResponse,
    PlanResponse,
    StreamedPlanResponse,
    TrajectoryResponse,
    WorkspaceResponse,
)
from service.app.shared_workspaces import find_workspace, publish
from service.app.state import ServiceState
from service.app.workspaces import build_workspace
from service.errors import C2GError, InvalidConfigurationError, InvalidWorkspaceError
from service.planner import Planner, PlanningScene, PlanOptions, PlanResult
from service.planner.options import InvalidPlanOptionsError
from service.planner.result import PlanStatus, failed_plan
from service.planner.stages import Stage, StageTimings
from service.planner.streaming import StreamedPlan, TrajectoryChunk, plan_streamed


class NoModelError(C2GError, KeyError):
    """A request that needs the learned model, for a robot served without one."""

    def __init__(self, robot: str, served: tuple[str, ...]) -> None:
        super().__init__(f"no model is served for robot {robot!r}; expected one of: {', '.join(served) or 'none'}")

    def __str__(self) -> str:
        return self.args[0]


class PlanCancelled(Exception):
    """The plan was cancelled before it started."""


@dataclass(frozen=True)
class ResolvedWorkspace:
    entry: CachedWorkspace
    cached: bool
    ms: float


def create_workspace(state: ServiceState, robot_name: str, spec: WorkspaceSpec) -> ResolvedWorkspace:
    """Build (or find) the cached scene for obstacles ``spec``: checkers and, with a model, generated weights."""
    began = time.perf_counter()
    robot = state.robot(robot_name)
    workspace = build_workspace(robot, spec, state.settings.max_points)
    key = workspace_id(robot.name, workspace.fingerprint)
    runtime = state.models.runtime(robot.name)
    entry, cached = state.cache.get_or_build(key, robot.name, lambda: PlanningScene.build(robot, workspace, runtime))
    state.metrics.cache_size.set(len(state.cache))
    if not cached:
        publish(state, entry)
    return ResolvedWorkspace(entry, cached, (time.perf_counter() - began) * 1e3)


def resolve_workspace(state: ServiceState, robot_name: str, ref: WorkspaceRef) -> ResolvedWorkspace:
    """The cached workspace ``ref.id`` (for ``robot_name``), or the one ``ref`` describes inline."""
    if ref.id is None:
        return create_workspace(state, robot_name, ref)
    began = time.perf_counter()
    robot = state.robot(robot_name)
    entry = find_workspace(state, ref.id)
    if entry.robot != robot.name:
        raise InvalidWorkspaceError(f"workspace {ref.id!r} is for robot {entry.robot!r}; expected a workspace "
                                    f"created for {robot.name!r}")
    return ResolvedWorkspace(entry, True, (time.perf_counter() - began) * 1e3)


def workspace_response(resolved: ResolvedWorkspace) -> WorkspaceResponse:
    entry = resolved.entry
    return WorkspaceResponse(id=entry.id, robot=entry.robot, n_points=entry.n_points,
                             n_primitives=len(entry.scene.workspace.primitives),
                             encode_ms=round(entry.scene.encode_ms, 3), has_model=entry.scene.has_model,
                             cached=resolved.cached)


def plan_options(state: ServiceState, request: PlanRequest) -> PlanOptions:
    """The request's ``PlanOptions`` (``PlanOptionsSpec.plan_options``), its timeout capped by C2G_MAX_TIMEOUT_MS."""
    spec = request.options
    if spec.timeout_ms > state.settings.max_timeout_ms:
        raise InvalidPlanOptionsError(f"timeout_ms must be at most {state.settings.max_timeout_ms:g} ms "
                                      f"(C2G_MAX_TIMEOUT_MS); got {spec.timeout_ms:g}")
    return spec.plan_options()


def run_plan(state: ServiceState, request: PlanRequest, submitted_s: float,
             cancelled: threading.Event | None = None,
             on_validated_prefix: Callable[[np.ndarray], None] | None = None,
             on_chunk: Callable[[TrajectoryChunk], None] | None = None) -> PlanResponse:
    """Resolve the workspace and plan (in a pool thread); ``submitted_s`` (perf_counter) dates the queue wait.

    ``cancelled`` set before planning raises PlanCancelled; set during planning it stops the planner, which
    returns promptly with status ``cancelled``. ``on_validated_prefix(rows)`` gets the path's FCL-validated rows
    (k, dof) in order, from this thread (see service.planner.planner for when). With ``on_chunk`` the plan is
    streamed as time-parameterised chunks instead (``service.planner.streaming``) and the answer is a
    StreamedPlanResponse.
    """
    queue_ms = (time.perf_counter() - submitted_s) * 1e3
    options = plan_options(state, request)
    deadline = submitted_s + options.timeout_ms / 1e3  # everything from the request's arrival counts
    resolved = resolve_workspace(state, request.robot, request.workspace)
    entry = resolved.entry
    stop = cancelled.is_set if cancelled is not None else None
    streamed = None
    waiting = time.perf_counter()
    try:
        with entry.borrow(deadline, stop) as scene:  # one plan at a time per copy: FCL objects hold query state
            if stop is not None and stop():
                raise PlanCancelled
            began = time.perf_counter()
            left_ms = (deadline - began) * 1e3
            if left_ms <= 0:
                stage = Stage.WORKSPACE if waiting > deadline else Stage.COPY_WAIT
                result = _timed_out(request, stage, f"the deadline ({options.timeout_ms:g} ms) passed before "
                                    f"planning began (reading the request and building its workspace took "
                                    f"{(began - submitted_s) * 1e3:.0f} ms)")
            else:
                result, streamed = _plan_in_scene(scene, request, replace(options, timeout_ms=left_ms), stop,
                                                  on_validated_prefix, on_chunk)
            plan_s = time.perf_counter() - began
    except CopyWaitCancelled:
        raise PlanCancelled from None
    except CopyWaitTimeout as error:
        result, began, plan_s = _timed_out(request, Stage.COPY_WAIT, str(error)), time.perf_counter(), 0.0
    state.metrics.plans.labels(entry.robot, str(result.planner), str(result.status)).inc()
    state.metrics.plan_seconds.labels(entry.robot).observe(plan_s)
    timing = replace(result.timings_ms, queue=round(queue_ms, 3), workspace=round(resolved.ms, 3),
                     copy_wait=round((began - waiting) * 1e3, 3),
                     total=round((time.perf_counter() - submitted_s) * 1e3, 3))
    response = plan_response(result, entry.id, timing, entry.scene.robot.joint_names)
    if on_chunk is None:
        return response
    if streamed is None:  # the deadline passed before planning began: the robot stays at the start
        streamed = StreamedPlan(result, stopped_at=np.asarray(request.start, dtype=float))
    return StreamedPlanResponse(**response.model_dump(exclude={"times"}), reached_goal=streamed.reached_goal,
                                stopped_at=streamed.stopped_at.tolist(), chunks=len(streamed.chunks),
                                motion_duration_s=streamed.duration_s)


def _plan_in_scene(scene: PlanningScene, request: PlanRequest, options: PlanOptions, stop, on_validated_prefix,
                   on_chunk) -> tuple[PlanResult, StreamedPlan | None]:
    """Plan ``request`` in its borrowed scene within ``options.timeout_ms``: a pose goal is solved to a goal set
    first (its IK counts against the deadline); streamed as chunks with ``on_chunk``."""
    began = time.perf_counter()
    goal, goals, pose = request.goal, request.goals, None
    if request.goal_pose is not None:
        pose = resolve_pose_goal(scene, request.goal_pose, request.start)
        if pose.failed is not None:
            return pose.failed, None
        goals = pose.goals
        left_ms = options.timeout_ms - (time.perf_counter() - began) * 1e3
        options = replace(options, timeout_ms=max(left_ms, 1e-3))
    streamed = None
    if on_chunk is not None:
        streamed = plan_streamed(scene, options, request.start, goal, goals, stop=stop, on_chunk=on_chunk)
        result = streamed.result
    else:
        result = Planner(scene, options).plan(request.start, goal, goals, stop=stop,
                                              on_validated_prefix=on_validated_prefix)
    if pose is not None:
        result.timings_ms.ik = round(pose.goal_set.ms, 4)
        result.message = "; ".join(filter(None, [pose.goal_set.summary(), result.message]))
        result.goal_index = None  # an index into the IK solutions means nothing to the client
    return result, streamed


def _timed_out(request: PlanRequest, stage: Stage, message: str) -> PlanResult:
    return failed_plan(PlanStatus.TIMEOUT, stage, len(request.start), message)


def plan_response(result: PlanResult, workspace: str, timing: StageTimings,
                  joint_names: tuple[str, ...] = ()) -> PlanResponse:
    """The API answer of ``result``; ``timing``: its stage times with the service's (queue, workspace, copy_wait)."""
    trajectory = None
    if result.trajectory is not None:
        t = result.trajectory
        trajectory = TrajectoryResponse(method=t.method, joint_names=list(joint_names), duration_s=t.duration_s,
                                        times_s=t.times_s.tolist(),
                                        positions_rad=t.positions_rad.tolist(),
                                        velocities_rad_s=t.velocities_rad_s.tolist(),
                                        accelerations_rad_s2=t.accelerations_rad_s2.tolist())
    return PlanResponse(status=str(result.status), joint_names=list(joint_names), planner=str(result.planner),
                        times=trajectory,
                        length=result.length_rad, goal_index=result.goal_index, workspace_id=workspace,
                        predicted_cost=result.predicted_cost_rad, timing_ms=timing.as_dict(),
                        failed_stage=None if result.failed_stage is None else str(result.failed_stage),
                        message=result.message,
                        waypoints=result.waypoints.tolist(), segment_planners=list(result.segment_planners))


def run_cost(state: ServiceState, request: CostRequest) -> CostResponse:
    """The learned f(start, goal) (rad) for each pair, in the requested workspace."""
    robot = state.robot(request.robot)
    runtime = state.models.runtime(robot.name)
    if runtime is None:
        raise NoModelError(robot.name, tuple(state.models.models))
    starts = robot.validate_configurations(request.starts, "starts")
    goals = robot.validate_configurations(request.goals, "goals")
    if len(starts) != len(goals):
        if len(starts) == 1:
            starts = np.repeat(starts, len(goals), axis=0)
        elif len(goals) == 1:
            goals = np.repeat(goals, len(starts), axis=0)
        else:
            raise InvalidConfigurationError(f"starts ({len(starts)}) and goals ({len(goals)}) must have the same "
                                            f"length, or one of them length 1")
    entry = resolve_workspace(state, robot.name, request.workspace).entry
    costs = runtime.cost(entry.scene.weights, starts, goals)
    return CostResponse(costs=costs.tolist(), workspace_id=entry.id, model_version=state.models.version(robot.name))


CHECK_CHUNK = 64
"""Configurations /check hands FCL between looks at the deadline and the client."""


def run_check(state: ServiceState, request: CheckRequest, submitted_s: float,
              cancelled: threading.Event | None = None) -> CheckResponse:
    """FCL collision flags for each configuration (with the workspace, the table and the robot itself), in order,
    until ``request.timeout_ms`` after ``submitted_s`` (perf_counter) or until ``cancelled`` is set."""
    if request.timeout_ms > state.settings.max_timeout_ms:
        raise InvalidPlanOptionsError(f"timeout_ms must be at most {state.settings.max_timeout_ms:g} ms "
                                      f"(C2G_MAX_TIMEOUT_MS); got {request.timeout_ms:g}")
    deadline = submitted_s + request.timeout_ms / 1e3
    robot = state.robot(request.robot)
    configurations = robot.validate_configurations(request.configurations, "configurations")
    entry = resolve_workspace(state, robot.name, request.workspace).entry
    flags: list[np.ndarray] = []
    stop = cancelled.is_set if cancelled is not None else None
    try:
        with entry.borrow(deadline, stop) as scene:  # FCL objects hold per-query state
            for begin in range(0, len(configurations), CHECK_CHUNK):
                if time.perf_counter() > deadline or (stop is not None and stop()):
                    break
                flags.append(scene.exact.check_validated(configurations[begin:begin + CHECK_CHUNK]))
    except (CopyWaitTimeout, CopyWaitCancelled):
        pass  # nothing checked: the answer says so
    colliding = np.concatenate(flags) if flags else np.zeros(0, dtype=bool)
    return CheckResponse(in_collision=colliding.tolist(), workspace_id=entry.id, checked=len(colliding),
                         complete=len(colliding) == len(configurations))
