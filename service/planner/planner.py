"""``plan``: the learned descent, FCL validation, repair (roadmap, RRT-Connect), shortcutting, time parameterisation.

A returned path always passed FCL on every edge at ``options.validation``. A solvable problem does not come back
without a path because the learned part failed: the repair first queries the robot's roadmap when it ships one
(``roadmap_repair``: invalidated for the scene in the background, a few ms per query once ready), then plans with
RRT-Connect until the deadline; both grow from waypoints of the validated descent prefix (the start among them,
so the repair never has less to work with than a planner from the start alone; only from the prefix's end when
that prefix was already reported).

``plan(..., stop=...)``: a cooperative stop signal, looked at wherever the deadline is (descent steps, FCL validation
chunks, shortcut rounds, RRT-Connect's termination condition, between stages and goals); once it is seen true the
call returns promptly with status CANCELLED and no path.

``plan(..., on_validated_prefix=...)``: progress. Called with new rows (k, dof) of the path, in path order, only
once every edge up to them passed FCL; the rows reported over a call are always a prefix of the returned path (all
of it on success). With one candidate goal, the path is reported chunk by chunk as FCL certifies it: with
``smooth=False`` the descent's prefix (kept as it is: a repair continues from its end), with ``smooth=True`` the
shortcut descent path when the descent reached the goal (validated once shortcut; if an edge fails, the certified
prefix is kept and RRT-Connect continues from its end, unsmoothed); a repair's part is reported once the whole
repair passed, and a path that is shortcut only after a repair is reported when final. With several goals
(another goal may be chosen) the final path is reported in one call just before the call returns. A plan
that fails after reporting rows (the repair found nothing, the deadline or a stop) returns no path: what was
reported is valid but leads nowhere.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from service.collision.motion import MotionResolution, same_steps
from service.errors import InvalidConfigurationError
from service.planner.cost_functions import CostToGo, JointDistanceCost, LearnedCost, goal_lift, wrapped_difference
from service.planner.descent import Descent
from service.planner.options import PlanOptions
from service.planner.repair import repair
from service.planner.result import PlannerName, PlanResult, PlanStatus, Trajectory, failed_plan, path_length_rad
from service.planner.sampling import SamplingPlanner
from service.planner.scene import PlanningScene
from service.planner.shortcut import shortcut
from service.planner.stages import Stage, StageTimings
from service.planner.timing import time_parameterize
from service.planner.validation import ValidationDeadline, ValidationStopped, first_invalid_edge

GOAL_SNAP_RAD = 1e-9  # a path's last row this close to the goal is set to it exactly
DESCENT_SHARE = 0.25  # with fallback on, the descent may use at most this share of the time left
SMOOTH_SHARE = 0.25  # shortcutting may use at most this share of the time left (validation needs the rest)
_REPAIRED_BY = {("rrtconnect", "none"): PlannerName.RRTCONNECT, ("rrtconnect", "greedy"): PlannerName.GREEDY,
                ("rrtconnect", "c2g"): PlannerName.C2G_RRTCONNECT, ("roadmap", "none"): PlannerName.ROADMAP,
                ("roadmap", "greedy"): PlannerName.GREEDY, ("roadmap", "c2g"): PlannerName.C2G_ROADMAP}
PREFIX_VALIDATION_SHARE = 0.25  # of the time left: a failed descent's prefix validation (the certified part is kept)


@dataclass
class _Call:
    """One plan call's stop signal, progress reporting (see the module docstring) and stage timings."""

    stop: Callable[[], bool] | None = None
    report: Callable[[np.ndarray], None] | None = None
    early: bool = False  # report the descent's validated prefix as it is certified (it is kept as it is)
    single_goal: bool = False  # report the shortcut descent path as it is certified (its prefix is kept)
    reported: list[np.ndarray] = field(default_factory=list)
    descent_stops: list[str] = field(default_factory=list)  # why each goal's descent ended ("goal" if it got there)
    timings: StageTimings = field(default_factory=StageTimings.planner)
    stage: Stage = Stage.SCREEN  # the stage running, or the last one that ran
    _stopped: bool = False

    @contextmanager
    def running(self, stage: Stage) -> Iterator[None]:
        """Time the block into ``stage`` (also when it raises) and remember it as the stage running."""
        self.stage = stage
        with self.timings.timed(stage):
            yield

    def stopped(self) -> bool:
        """Whether the stop signal fired (sticky: once seen true, true for the rest of the call)."""
        if not self._stopped and self.stop is not None and self.stop():
            self._stopped = True
        return self._stopped

    @property
    def count(self) -> int:
        return len(self.reported)

    def report_path(self, waypoints: np.ndarray, upto: int | None = None) -> None:
        """Report rows ``waypoints[count:upto]`` (FCL-certified by the caller); the rows already reported must be
        ``waypoints[:count]``."""
        if self.report is None:
            return
        upto = len(waypoints) if upto is None else upto
        if upto <= self.count:
            return
        if self.count and not np.array_equal(np.asarray(self.reported), waypoints[:self.count]):
            raise AssertionError("the reported waypoints are not a prefix of the path")  # a planner bug
        rows = np.array(waypoints[self.count:upto], dtype=np.float64)
        self.reported.extend(rows)
        self.report(rows)


@dataclass
class _Attempt:
    """One goal's outcome: a validated path (``waypoints`` (T, dof) rad) or a failure status, its message and the
    stage it failed in."""

    waypoints: np.ndarray | None
    planner: PlannerName
    segment_planners: tuple[str, ...]
    descent_reached: bool
    status: PlanStatus
    message: str
    smoothed: bool = False  # the waypoints are already shortcut (and validated)
    unsmoothed_length_rad: float | None = None
    failed_stage: Stage | None = None


def _failed(status: PlanStatus, stage: Stage, message: str) -> _Attempt:
    """The attempt that found no path: it ended in ``stage`` with ``status``."""
    return _Attempt(None, PlannerName.NONE, (), False, status, message, failed_stage=stage)


class Planner:
    """Plans in one scene; keeps its descent and RRT-Connect objects for later queries."""

    def __init__(self, scene: PlanningScene, options: PlanOptions | None = None, greedy: bool = False) -> None:
        self.scene, self.options = scene, options or PlanOptions()
        self.greedy = greedy
        self.cost: CostToGo | None
        if greedy:
            self.cost = JointDistanceCost(scene.robot.continuous_joints)
        elif scene.has_model and self.options.use_model:
            self.cost = LearnedCost(scene.runtime, scene.weights)
        else:
            self.cost = None
        # fast-checker motion checks: adaptive where the checker is compiled (certified steps, never coarser than
        # the resolution; one compiled march per segment), else every configuration at the resolution in one batch
        # (the numpy march's one call per step costs more than it saves for single motions)
        self.motion = MotionResolution(self.options.validation.max_link_displacement_m,
                                       self.options.validation.max_joint_step_rad, adaptive=scene.fast.compiled)
        self.descent = Descent(scene, self.cost, self.options.descent, self.motion) if self.cost else None
        self._rrtconnect: SamplingPlanner | None = None

    @property
    def rrtconnect(self) -> SamplingPlanner:
        if self._rrtconnect is None:
            self._rrtconnect = SamplingPlanner(self.scene, "rrtconnect", self.motion)
        return self._rrtconnect

    def plan(self, start, goal=None, goals=None, stop: Callable[[], bool] | None = None,
             on_validated_prefix: Callable[[np.ndarray], None] | None = None) -> PlanResult:
        """Plan from ``start`` (dof,) to ``goal`` (dof,) or the best reachable of ``goals`` (G, dof); rad.

        Start or goals outside the joint limits (beyond 1e-6 rad, which is clamped) or of the wrong shape raise
        InvalidConfigurationError; collisions, no path, the deadline and a stop are statuses. ``stop()`` (e.g. a
        threading.Event's ``is_set``) ends the call early with CANCELLED; ``on_validated_prefix(rows)`` receives
        the path's FCL-validated rows (k, dof) in order (see the module docstring for when). Both are called in
        the planning thread.
        """
        began = time.perf_counter()
        opts, robot = self.options, self.scene.robot
        deadline = began + opts.timeout_ms / 1e3
        start_q, goal_set = self._validated(start, goal, goals)
        checks_before = self.scene.check_counts()
        call = _Call(stop, on_validated_prefix)

        def finished(result: PlanResult) -> PlanResult:
            call.timings.total = (time.perf_counter() - began) * 1e3
            result.timings_ms = call.timings.rounded(4)
            after = self.scene.check_counts()
            result.collision_checks = {k: after[k] - checks_before[k] for k in after}
            result.descent_stops = tuple(call.descent_stops)
            return result

        def failed(status: PlanStatus, stage: Stage, message: str) -> PlanResult:
            return finished(failed_plan(status, stage, robot.dof, message))

        if self.scene.collides(start_q):
            return failed(PlanStatus.START_IN_COLLISION, Stage.SCREEN, "the start collides (FCL)")
        order = self._goal_order(start_q, goal_set)
        call.early, call.single_goal = not opts.smooth and len(order) == 1, len(order) == 1
        last: _Attempt | None = None
        tried = colliding = 0
        out_of_time = False
        for index in order:  # goals are screened (FCL) one at a time, best predicted first, within the deadline
            if call.stopped():
                break
            if time.perf_counter() > deadline:
                out_of_time = True
                break
            if self.scene.collides(goal_set[index]):
                colliding += 1
                continue
            tried += 1
            predicted = None if self.cost is None or self.greedy else self.cost.cost_at(start_q, goal_set[index])
            attempt = self._attempt(start_q, goal_set[index], deadline, call)
            last = attempt
            if attempt.waypoints is not None:
                waypoints = attempt.waypoints
                segments = attempt.segment_planners
                if opts.smooth and not attempt.smoothed:
                    waypoints, segments = self._smooth(waypoints, segments, deadline, call)
                trajectory = None
                if opts.time_parameterize and not call.stopped():
                    trajectory = self._time_parameterize(waypoints, deadline, call)
                if call.stopped():
                    break
                waypoints = _ending_on(waypoints, goal_set[index], robot.continuous_joints)
                call.report_path(waypoints)
                return finished(PlanResult(
                    PlanStatus.SUCCESS, attempt.planner, waypoints, int(index), path_length_rad(waypoints), predicted,
                    segment_planners=tuple(segments), descent_reached_goal=attempt.descent_reached,
                    trajectory=trajectory, message=attempt.message,
                    unsmoothed_length_rad=attempt.unsmoothed_length_rad or path_length_rad(attempt.waypoints)))
            if time.perf_counter() > deadline:
                out_of_time = True
                break
        if colliding == len(goal_set):
            which = "the goal collides" if len(goal_set) == 1 else f"all {len(goal_set)} goals collide"
            return failed(PlanStatus.GOAL_IN_COLLISION, Stage.SCREEN, f"{which} (FCL)")
        goals_note = '' if len(goal_set) == 1 else (f' ({tried} of {len(goal_set)} goals tried, {colliding} '
                                                   f'found colliding)')
        if call.stopped():
            return failed(PlanStatus.CANCELLED, call.stage, f"stopped by the caller after "
                          f"{(time.perf_counter() - began) * 1e3:.0f} ms{goals_note}")
        if last is None:
            status = PlanStatus.TIMEOUT if out_of_time else PlanStatus.NO_PATH
            reason = "the deadline passed before a collision-free goal was found" if out_of_time else "no goal tried"
            return failed(status, Stage.SCREEN, f"{reason}{goals_note}")
        return failed(last.status, last.failed_stage or call.stage, f"{last.message}{goals_note}".strip())

    def _validated(self, start, goal, goals) -> tuple[np.ndarray, np.ndarray]:
        robot = self.scene.robot
        if (goal is None) == (goals is None):
            raise InvalidConfigurationError("give exactly one of goal (dof,) or goals (G, dof)")
        start_q = robot.validate_configuration(start, "start")
        if goal is not None:
            goal_set = robot.validate_configuration(goal, "goal")[None]
        else:
            goal_set = robot.validate_configurations(goals, "goals")
            if len(goal_set) == 0:
                raise InvalidConfigurationError(f"goals must hold at least one configuration of {robot.dof} joints")
        return start_q, goal_set

    def _goal_order(self, start: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Goal indices by predicted cost-to-go from the start (joint distance without a model), best first."""
        if len(goals) == 1:
            return np.zeros(1, dtype=np.intp)
        if self.cost is not None and not self.greedy:
            scores = self.cost.cost(np.repeat(start[None], len(goals), axis=0), goals)
        else:
            scores = np.linalg.norm(wrapped_difference(start, goals, self.scene.robot.continuous_joints), axis=1)
        return np.argsort(scores, kind="stable")

    def _attempt(self, start: np.ndarray, goal: np.ndarray, deadline: float, call: _Call) -> _Attempt:
        opts = self.options
        prefix, segments, reached = start[None], [], False
        reason = "no model"
        if self.descent is not None:
            with call.running(Stage.DESCENT):
                descent_deadline = deadline
                if opts.fallback:  # leave the repair most of what is left
                    descent_deadline = _share(deadline, DESCENT_SHARE)
                outcome = self.descent.run(start, goal, descent_deadline, call.stopped)
            if outcome.reason == "stopped":
                return _failed(PlanStatus.CANCELLED, Stage.DESCENT, "stopped in the descent")
            if not outcome.reached and not opts.fallback:
                call.descent_stops.append(outcome.reason)
                status = PlanStatus.TIMEOUT if outcome.reason == "deadline" else PlanStatus.NO_PATH
                return _failed(status, Stage.DESCENT, f"descent stopped ({outcome.reason}) and fallback is off")
            if outcome.reached and opts.smooth:  # shortcut first: then only the shorter path needs FCL
                try:
                    quick = self._smoothed_descent(outcome.waypoints, goal, deadline, call)
                except ValidationDeadline as stopped:
                    return _failed(PlanStatus.TIMEOUT, Stage.VALIDATE, f"descent reached the goal; {stopped}")
                if quick is not None:
                    call.descent_stops.append("goal")
                    return quick
            # a failed descent's prefix only seeds the repair: its validation may take a share of the time left,
            # and what it certified by then is kept (the repair needs the rest)
            bounded = not outcome.reached and opts.fallback and not call.early
            certified = [0]

            def on_certified(edges: int) -> None:
                certified[0] = edges
                if call.early:
                    call.report_path(outcome.waypoints, edges + 1)

            reason = outcome.reason
            try:
                with call.running(Stage.VALIDATE):
                    bad = first_invalid_edge(self.scene, outcome.waypoints, opts.validation,
                                             _share(deadline, PREFIX_VALIDATION_SHARE) if bounded else deadline,
                                             call.stopped, on_certified, self._descent_certified(outcome.waypoints))
            except ValidationDeadline as stopped:
                if not bounded or isinstance(stopped, ValidationStopped):
                    return _failed(PlanStatus.TIMEOUT, Stage.VALIDATE, f"descent stopped ({outcome.reason}); {stopped}")
                bad, reason = None, f"{reason}; {certified[0]} of its edges validated in their share"
                outcome = replace(outcome, waypoints=outcome.waypoints[:certified[0] + 1], reached=False)
            if bad is None:
                prefix = outcome.waypoints
                reached = outcome.reached
            else:
                prefix, reason = outcome.waypoints[:bad + 1], f"edge {bad} failed FCL validation"
            call.descent_stops.append("goal" if reached else "validation" if bad is not None else outcome.reason)
            segments = [self.cost.name] * (len(prefix) - 1)
            if reached:
                planner = PlannerName.GREEDY if self.greedy else PlannerName.C2G
                return _Attempt(prefix, planner, tuple(segments), True, PlanStatus.SUCCESS, "")
        if not opts.fallback:
            status = PlanStatus.TIMEOUT if reason == "deadline" else PlanStatus.NO_PATH
            return _failed(status, Stage.DESCENT, f"descent stopped ({reason}) and fallback is off")
        return self._repair_from(prefix, segments, goal, f"descent stopped ({reason})", deadline, call,
                                 report=call.early)

    def _certified_if_same_resolution(self, certified: np.ndarray) -> np.ndarray | None:
        """``certified`` edge flags for validation when the stages' motion checks ran at the validation resolution
        (``self.motion`` is built from it, so always unless a caller changed one of them), else None."""
        return certified if same_steps(self.motion, self.options.validation) else None

    def _descent_certified(self, waypoints: np.ndarray) -> np.ndarray | None:
        """Edge flags of a descent path: each step was checked free as a whole edge by the descent (fast checker,
        ``self.motion``)."""
        return self._certified_if_same_resolution(np.ones(len(waypoints) - 1, dtype=bool))

    def _smoothed_descent(self, waypoints: np.ndarray, goal: np.ndarray, deadline: float,
                          call: _Call) -> _Attempt | None:
        """The shortcut descent path as a finished attempt when it passes FCL. With one goal it is reported as FCL
        certifies it; if an edge then fails, the certified prefix is kept and RRT-Connect plans on from its end.
        With several goals a failure gives None (the raw descent path is validated instead)."""
        name = self.cost.name
        with call.running(Stage.SMOOTH):
            short = shortcut(self.scene, waypoints, [name] * (len(waypoints) - 1), self.options.smoothing,
                             self.motion, _share(deadline, SMOOTH_SHARE), call.stopped,
                             self._descent_certified(waypoints))
        smoothed, labels = short.waypoints, short.labels
        with call.running(Stage.VALIDATE):
            bad = first_invalid_edge(self.scene, smoothed, self.options.validation, deadline, call.stopped,
                                     (lambda edges: call.report_path(smoothed, edges + 1)) if call.single_goal
                                     else None, self._certified_if_same_resolution(short.certified))
        planner = PlannerName.GREEDY if self.greedy else PlannerName.C2G
        if bad is None:
            return _Attempt(smoothed, planner, tuple(labels), True, PlanStatus.SUCCESS, "", smoothed=True,
                            unsmoothed_length_rad=path_length_rad(waypoints))
        if not call.single_goal:
            return None
        prefix = smoothed[:bad + 1]  # certified (and maybe reported): kept as it is
        call.report_path(smoothed, bad + 1)
        reason = f"shortcut descent edge {bad} failed FCL validation"
        if not self.options.fallback:
            return _failed(PlanStatus.NO_PATH, Stage.VALIDATE, f"{reason} and fallback is off")
        return self._repair_from(prefix, list(labels[:bad]), goal, reason, deadline, call, report=True,
                                 smoothed=True)

    def _repair_from(self, prefix: np.ndarray, segments: list[str], goal: np.ndarray, context: str, deadline: float,
                     call: _Call, report: bool, smoothed: bool = False) -> _Attempt:
        """The attempt that keeps a part of ``prefix`` (k, dof; FCL-validated, labelled by ``segments``) and plans on
        with the repair (``repair.repair``: the roadmap, then RRT-Connect). Unreported, every waypoint of the prefix
        (at most ``options.repair.roots``, evenly spaced, the start and the end among them) is a root the repair may
        grow from, so a descent that ended in a dead end costs the repair nothing but time, and the path keeps the
        prefix up to the root it grew from; ``report``: the prefix
        may have been reported, so the repair grows from its end alone and the whole validated path is reported;
        ``smoothed``: do not shortcut it again."""
        opts = self.options
        roots = np.array([len(prefix) - 1]) if report else opts.repair.root_indices(len(prefix))
        call.stage = Stage.REPAIR
        try:
            found = repair(self.scene, lambda: self.rrtconnect, prefix[roots], goal, deadline, opts.repair,
                           opts.validation, opts.timeout_ms, call.timings, call.stopped)
        except ValidationDeadline as stopped:
            return _failed(PlanStatus.TIMEOUT, Stage.VALIDATE, f"{context}; the repair found a path but {stopped}")
        repaired, repairer = found.waypoints, found.repairer
        if repaired is None:
            if not found.searched:  # the earlier stages used the whole deadline
                return _failed(PlanStatus.TIMEOUT, Stage.REPAIR, f"{context}; no time was left for RRT-Connect")
            tried = "the roadmap and RRT-Connect" if self.scene.roadmap is not None else "RRT-Connect"
            return _failed(PlanStatus.NO_PATH, Stage.REPAIR, f"{context}; {tried} found no path before the deadline")
        kept = int(roots[found.root])
        waypoints = np.concatenate([prefix[:kept + 1], repaired[1:]])
        if report:  # every edge passed FCL: the prefix (maybe reported already) and the repair
            call.report_path(waypoints)
        labels = tuple(segments[:kept]) + (repairer,) * (len(repaired) - 1)
        planner = _REPAIRED_BY[repairer, "none" if self.descent is None else "greedy" if self.greedy else "c2g"]
        if kept < len(prefix) - 1:
            name = "the roadmap" if repairer == "roadmap" else "RRT-Connect"
            context = f"{context}; {name} grew from descent waypoint {kept} of {len(prefix) - 1}"
        return _Attempt(waypoints, planner, labels, False, PlanStatus.SUCCESS, context, smoothed=smoothed,
                        unsmoothed_length_rad=path_length_rad(waypoints) if smoothed else None)

    def _smooth(self, waypoints: np.ndarray, segments: tuple[str, ...], deadline: float,
                call: _Call) -> tuple[np.ndarray, tuple[str, ...]]:
        with call.running(Stage.SMOOTH):  # every edge of ``waypoints`` passed validation (FCL where needed)
            short = shortcut(self.scene, waypoints, list(segments), self.options.smoothing, self.motion,
                             _share(deadline, SMOOTH_SHARE), call.stopped,
                             self._certified_if_same_resolution(np.ones(len(waypoints) - 1, dtype=bool)))
        smoothed, labels = short.waypoints, short.labels
        if len(smoothed) == len(waypoints) and np.array_equal(smoothed, waypoints):
            return waypoints, segments
        try:
            with call.running(Stage.VALIDATE):
                valid = first_invalid_edge(self.scene, smoothed, self.options.validation, deadline,
                                           call.stopped, certified=self._certified_if_same_resolution(
                                               short.certified)) is None
        except ValidationDeadline:  # keep the validated unsmoothed path
            valid = False
        if valid and path_length_rad(smoothed) <= path_length_rad(waypoints):
            return smoothed, tuple(labels)
        return waypoints, segments

    def _time_parameterize(self, waypoints: np.ndarray, deadline: float, call: _Call) -> Trajectory:
        """TOPP-RA along a spline (FCL-checked) while time is left; past the deadline, the exact stop-at-waypoints
        profile along the validated edges (no further checks needed)."""
        with call.running(Stage.TIME_PARAMETERIZE):
            return time_parameterize(self.scene, waypoints, self.options.validation,
                                     smooth=time.perf_counter() < deadline, timing=self.options.trajectory)


def _share(deadline: float, share: float) -> float:
    """A stage deadline: now plus ``share`` of the time left before ``deadline`` (perf_counter s)."""
    now = time.perf_counter()
    return now + share * max(deadline - now, 0.0)


def _ending_on(waypoints: np.ndarray, goal: np.ndarray, continuous: np.ndarray) -> np.ndarray:
    """waypoints (T, dof) whose last row, within GOAL_SNAP_RAD of the goal (or of its lift by 2π turns), is set to
    exactly that: the stages' wrapping and interpolation leave it 1e-16 rad off, and a caller compares with ==."""
    lift = goal_lift(waypoints[-1], goal, continuous)
    if np.abs(waypoints[-1] - lift).max() <= GOAL_SNAP_RAD and (waypoints[-1] != lift).any():
        waypoints = waypoints.copy()
        waypoints[-1] = lift
    return waypoints


def plan(robot, workspace, start, goal=None, goals=None, options: PlanOptions | None = None,
         runtime=None, stop: Callable[[], bool] | None = None,
         on_validated_prefix: Callable[[np.ndarray], None] | None = None) -> PlanResult:
    """One-shot planning: build the scene (checkers; with ``runtime``, encode the workspace) and plan in it
    (``stop`` and ``on_validated_prefix`` as for ``Planner.plan``; the scene set-up is not interrupted).

    For many queries in one workspace, build a PlanningScene and a Planner once instead.
    """
    began = time.perf_counter()
    scene = PlanningScene.build(robot, workspace, runtime)
    setup_ms = (time.perf_counter() - began) * 1e3
    options = options or PlanOptions()
    remaining = options.timeout_ms - setup_ms
    if remaining <= 0:
        remaining = 1e-3
    result = Planner(scene, replace(options, timeout_ms=remaining)).plan(start, goal, goals, stop,
                                                                          on_validated_prefix)
    result.timings_ms = replace(result.timings_ms, encode=round(scene.encode_ms, 4), scene=round(scene.build_ms, 4),
                                total=round((time.perf_counter() - began) * 1e3, 4))
    return result
