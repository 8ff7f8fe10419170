"""A plan a controller can start on: time-parameterised chunks, each sent once FCL certified its path.

``plan_streamed`` commits to a first chunk early: the learned descent runs for ``first_descent_ms`` (and at most
``first_descent_steps``); its path so far (fast-checker free) is shortcut, validated with FCL (the certified
prefix is kept) and timed, and handed to ``on_chunk`` while the rest is planned (``Planner.plan``: descent,
repair, shortcut) from that chunk's end. Rows of the rest go out as later chunks: as soon as the motion already
sent would end within ``lookahead_s`` (wall clock since the first chunk went out), else all at once when the plan
is done, so a plan that finishes while the robot still moves adds one join.

Joins: every chunk is stop-safe: it ends at rest at a certified waypoint, within the (scaled) joint limits, so a
controller that gets nothing more stops safely there. With ``PlanOptions.joins`` ``"velocity"`` (the default; the
API's ``options.joins``), a later chunk carries the velocity across its join where it can: it *replaces the previous
chunk's tail* from a switch time t_k (``replaces_from_s``) at least ``switch_lead_s`` ahead of the motion clock (wall
time since the first chunk went out), before the previous chunk ends; its first sample is exactly the previous
trajectory's sample at t_k (time, position and velocity), and it follows a TOPP-RA spline
(``time_parameterize_from_state``, leaving with that velocity) through the rest of the previous chunk's path (its
samples ahead, thinned to knots ``KNOT_SPACING_RAD`` apart, and its end) and then the newly planned rows, FCL-checked
before it is sent. Where the earliest switch time fails, later ones are tried (``_switch_candidates``: in the previous
chunk's final braking, slower and with more time to certify) within ``REPLACEMENT_BUDGET_S``; where none succeeds it
falls back to the join at rest (the new chunk starts where and when the previous one ends, at rest; ``fallback`` says
why): the rest arrived after the previous chunk's last switch time, no timing from the switch state stays within the
limits (TOPP-RA finds none, or none within the limits), the spline collides (FCL), its check did not finish
``SEND_MARGIN_S`` before t_k, or the deadline had passed. Position and velocity are continuous at every join
(acceleration may jump). A chunk is never revised otherwise: when the rest fails, the motion ends at rest at the end
of the last chunk (``stopped_at``). With ``"at_rest"`` every later chunk joins at rest (no ``fallback``).

Slow approach (``StreamOptions.slow_approach``, velocity joins only): a chunk timed at its waypoints that does not end
at the goal covers the last APPROACH_SHARE of its last edge at one low speed (``timing.SlowApproach``), chosen so that
it still moves when the plan's deadline comes (at most APPROACH_WAIT_MAX_S ahead, plus the switch lead and
APPROACH_MARGIN_S): a rest planned after the plain profile would have stopped can still switch with the velocity.

A descent that stalls, is blocked, or is out of model (no descent) commits nothing early: the plan runs from the
start and its rows stream as above.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from service.collision.motion import same_steps
from service.planner.cost_functions import wrapped_difference
from service.planner.descent import Descent
from service.planner.options import PlanOptions
from service.planner.planner import Planner
from service.planner.result import PlannerName, PlanResult, PlanStatus, Trajectory, failed_plan, path_length_rad
from service.planner.scene import PlanningScene
from service.planner.shortcut import shortcut
from service.planner.stages import InvalidPlanOptionsError, Stage, StageTimings
from service.planner.timing import SlowApproach, time_parameterize, time_parameterize_from_state
from service.planner.validation import ValidationDeadline, first_invalid_edge

GOAL_TOLERANCE_RAD = 1e-9  # a chunk whose last row is this close to a goal ends the motion there
_AFTER_DESCENT = {PlannerName.ROADMAP: PlannerName.C2G_ROADMAP, PlannerName.RRTCONNECT: PlannerName.C2G_RRTCONNECT}
SPLINE_BUDGET_S = 0.1  # a later chunk's TOPP-RA spline must pass FCL within this, else it stops at its waypoints
KNOT_SPACING_RAD = 0.15  # a replacement's spline follows the previous chunk's path through knots this far apart
TIGHT_KNOT_SPACING_RAD = 0.04  # ... and, where that spline collides, through knots this far apart along both paths
SWITCH_SPEED_FRACTION = 0.97  # switch only where every joint is below this fraction of its velocity limit (the
# spline from there needs room under the limit: TOPP-RA holds it at its grid points only)
SEND_MARGIN_S = 0.05  # a replacement goes out only if its switch time is still this far ahead of the motion clock
REPLACEMENT_BUDGET_S = 0.25  # no further switch time is tried once a replacement has taken this long
BRAKING_SWITCH_FRACTIONS = (0.6, 0.3)  # later switch times: where the final braking has slowed to these fractions
APPROACH_SHARE = 0.3  # a chunk that does not end at the goal covers this share of its last edge slowly ...
APPROACH_WAIT_MAX_S = 1.0  # ... so that it still moves when the plan's deadline (at most this far ahead) comes
APPROACH_MARGIN_S = 0.15  # ... and this much longer (a replacement's attempt before the switch time)


@dataclass(frozen=True)
class StreamOptions:
    """first_descent_ms: the descent's budget for the first chunk (at most a quarter of the deadline).
    first_descent_steps: also at most this many descent steps (of 0.1 rad) in the first chunk (None: no cap). A
        longer commitment gives the controller more motion to start on, but may lead into a dead end that the rest
        must find its way out of (on the gen3 cage scenes, uncapped: 40 % reached against 52 % for the whole plan;
        capped at 10: even).
    lookahead_s: send certified rows as a chunk once the motion sent so far ends within this many seconds.
    smooth_first: time the first chunk with the TOPP-RA spline, FCL-checked (tens of ms on gen3); False: the
        stop-at-waypoints profile along its certified edges (exact, about a millisecond). Later chunks use the spline
        while the deadline has not passed.
    switch_lead_s: a replacement's switch time is at least this far ahead of the motion clock when its timing
        begins (time to time, certify and send it).
    slow_approach: with velocity joins, a chunk timed at its waypoints that does not end at the goal covers the last
        APPROACH_SHARE of its last edge slowly (``timing.SlowApproach``), so that it is still moving when the plan's
        deadline comes (at most APPROACH_WAIT_MAX_S ahead) and a rest planned late can take over with the velocity
        instead of joining at rest; False: it brakes straight to rest.
    approach_min_speed: the slow approach's speed is no lower than this fraction of its edge's top speed.
    first_chunk_edges: with velocity joins, a first chunk that does not reach the goal covers at most this many edges
        of the committed prefix (the rest of it goes out with the next chunk, which replaces its tail moving): timed
        at its waypoints, the first chunk would come to rest at each of its corners (None: the whole prefix)."""

    first_descent_ms: float = 5.0
    first_descent_steps: int | None = 10
    lookahead_s: float = 0.25
    smooth_first: bool = False
    switch_lead_s: float = 0.3
    slow_approach: bool = True
    first_chunk_edges: int | None = 1
    approach_min_speed: float = 0.1

    def __post_init__(self) -> None:
        edges = self.first_chunk_edges
        if edges is not None and (isinstance(edges, bool) or not isinstance(edges, int) or edges < 1):
            raise InvalidPlanOptionsError(f"StreamOptions.first_chunk_edges must be an integer >= 1 or None; got "
                                          f"{edges!r}")
        if not 0.0 < self.approach_min_speed <= 1.0:
            raise InvalidPlanOptionsError(f"StreamOptions.approach_min_speed must be in (0, 1]; got "
                                          f"{self.approach_min_speed!r}")


class Join:
    """How a chunk starts: the motion's ``START``, ``VELOCITY`` (replaces the previous chunk's tail from
    ``replaces_from_s``, velocity carried) or ``AT_REST`` (from the previous chunk's end, at rest)."""

    START = "start"
    VELOCITY = "velocity"
    AT_REST = "at_rest"


@dataclass(frozen=True)
class TrajectoryChunk:
    """One chunk: ``trajectory`` (times from the motion's start, s) from ``waypoints[0]`` to rest at
    ``waypoints[-1]`` through the knots ``waypoints`` (k, dof) rad (certified rows, or for a velocity join the
    previous chunk's state at its switch time, knots along its path ahead and the new rows); ``ends_at_goal``: the
    motion's last. ``join``: a ``Join``; ``replaces_from_s``: the switch time (s) of a velocity join (the previous
    chunk's points after it no longer apply), else None; ``fallback``: why a later chunk joins at rest."""

    index: int
    trajectory: Trajectory
    waypoints: np.ndarray
    ends_at_goal: bool
    sent_after_ms: float  # since plan_streamed was called
    join: str = Join.START
    replaces_from_s: float | None = None
    fallback: str | None = None


@dataclass
class StreamedPlan:
    """``result``: the whole plan (waypoints: every chunk's rows, the join rows once); ``chunks`` as sent;
    ``reached_goal``: the chunks end at the goal; ``stopped_at`` (dof,): where the motion ends at rest."""

    result: PlanResult
    chunks: list[TrajectoryChunk] = field(default_factory=list)
    reached_goal: bool = False
    stopped_at: np.ndarray | None = None

    @property
    def first_chunk_ms(self) -> float | None:
        return self.chunks[0].sent_after_ms if self.chunks else None

    @property
    def duration_s(self) -> float:
        return self.chunks[-1].trajectory.duration_s if self.chunks else 0.0

    @property
    def velocity_joins(self) -> int:
        return sum(c.join == Join.VELOCITY for c in self.chunks)

    @property
    def rest_joins(self) -> int:
        return sum(c.join == Join.AT_REST for c in self.chunks)


class _Chunker:
    """Times rows into chunks and hands them on (see the module docstring for when)."""

    def __init__(self, scene: PlanningScene, options: PlanOptions, stream: StreamOptions, began: float,
                 goal_set: np.ndarray, on_chunk: Callable[[TrajectoryChunk], None] | None) -> None:
        self.scene, self.options, self.stream, self.began = scene, options, stream, began
        self.deadline = began + options.timeout_ms / 1e3
        self.goal_set = goal_set
        self.on_chunk = on_chunk
        self.chunks: list[TrajectoryChunk] = []
        self.rows: list[np.ndarray] = []  # every certified row, the committed ones first
        self.sent_rows = 0  # rows covered by chunks sent
        self.first_sent: float | None = None
        self.timing_ms = 0.0
        self.carry_velocity = options.joins == Join.VELOCITY

    @property
    def end_time_s(self) -> float:
        return self.chunks[-1].trajectory.duration_s if self.chunks else 0.0

    def add(self, rows: np.ndarray) -> None:
        self.rows.extend(np.asarray(rows, dtype=np.float64))

    def motion_time_s(self) -> float:
        """The motion clock: wall time since the first chunk went out (a controller started no earlier), s."""
        return 0.0 if self.first_sent is None else time.perf_counter() - self.first_sent

    def due(self) -> bool:
        """Whether the motion sent so far (with velocity joins: its last chunk's braking) begins within
        lookahead_s (+ switch_lead_s), or nothing is sent yet."""
        if self.first_sent is None:
            return True
        if self.carry_velocity:
            until = _braking_from_s(self.chunks[-1].trajectory) - self.stream.switch_lead_s
        else:
            until = self.end_time_s
        return until - self.motion_time_s() < self.stream.lookahead_s

    def at_goal(self, q: np.ndarray) -> bool:
        """Whether q (dof,) is one of the goals (or its lift by whole turns on continuous joints)."""
        gap = wrapped_difference(q, self.goal_set, self.scene.robot.continuous_joints)
        return bool(np.any(np.all(np.abs(gap) <= GOAL_TOLERANCE_RAD, axis=1)))

    def send(self, smooth: bool = True, edges: int | None = None) -> None:
        """A chunk along the rows not yet sent (from the last chunk's end; at most ``edges`` edges of them), if they
        move: a velocity join where ``options.joins`` and ``smooth`` allow and it succeeds, else at rest from the
        last chunk's end, timed with the spline (``smooth``; for the first chunk ``smooth_first``, which gets
        SPLINE_BUDGET_S to pass FCL) or stopping at its waypoints."""
        first = max(self.sent_rows - 1, 0)
        path = np.asarray(self.rows[first:] if edges is None else self.rows[first:first + edges + 1])
        if len(path) < 2 or not np.any(np.abs(path[1:] - path[0]) > 1e-12):
            return
        began = time.perf_counter()
        fallback = None
        if self.chunks and self.carry_velocity:
            fallback = self._replacement(path, began) if smooth else "the plan's deadline had passed"
            if not isinstance(fallback, str):
                self._emit(*fallback, began, covered=first + len(path))
                return
        smooth = smooth if self.chunks else self.stream.smooth_first
        timed = time_parameterize(self.scene, path, self.options.validation, smooth=smooth,
                                  timing=self.options.trajectory, deadline=time.perf_counter() + SPLINE_BUDGET_S,
                                  approach=self._approach(path[-1]))
        offset = self.end_time_s
        timed = Trajectory(timed.times_s + offset, timed.positions_rad, timed.velocities_rad_s,
                           timed.accelerations_rad_s2, timed.method)
        self._emit(timed, path, Join.AT_REST if self.chunks else Join.START, None, began, fallback,
                   covered=first + len(path))

    def _approach(self, end: np.ndarray) -> SlowApproach | None:
        """The slow approach for a chunk ending at ``end`` (dof,), timed at its waypoints from now: None at the goal,
        with joins at rest, or when ``stream.slow_approach`` is off (see StreamOptions)."""
        if not (self.carry_velocity and self.stream.slow_approach) or self.at_goal(end):
            return None
        wait_s = min(max(self.deadline - time.perf_counter(), 0.0), APPROACH_WAIT_MAX_S)
        starts_in_s = max(self.end_time_s - self.motion_time_s(), 0.0) if self.chunks else 0.0
        return SlowApproach(APPROACH_SHARE, wait_s + self.stream.switch_lead_s + APPROACH_MARGIN_S - starts_in_s,
                            self.stream.approach_min_speed)

    def _replacement(self, path: np.ndarray, began: float):
        """(trajectory, knots, join, switch time) of a velocity join that replaces the last chunk's tail and goes on
        along ``path`` (its first row is that chunk's end), or the reason (str) there is none.

        Switch times are tried in the order of ``_switch_candidates`` (the earliest first, then later ones in the
        last chunk's final braking, slower and with more time to certify) while REPLACEMENT_BUDGET_S lasts and a
        candidate is still far enough ahead for an attempt as long as the last one; the reason is the last
        attempt's."""
        previous = self.chunks[-1].trajectory
        v_limits, _ = self.options.trajectory.limits(self.scene.robot)
        speed = np.max(np.abs(previous.velocities_rad_s) / v_limits, axis=1)
        ahead = np.nonzero((previous.times_s >= self.motion_time_s() + self.stream.switch_lead_s) & (speed > 1e-9)
                           & (speed <= SWITCH_SPEED_FRACTION) & (previous.times_s > previous.times_s[0]))[0]
        ahead = ahead[ahead < len(previous.times_s) - 1]
        if not len(ahead):
            return "the rest came after the previous chunk's last switch time"
        reason, needed = "the replacement's FCL check did not finish before its switch time", 0.0
        for k in _switch_candidates(previous, ahead, speed):
            t_k = float(previous.times_s[k])
            too_late = self.first_sent + t_k - SEND_MARGIN_S  # perf_counter s: past this, the switch would come late
            now = time.perf_counter()
            if now > began + REPLACEMENT_BUDGET_S:
                break
            if too_late - now < needed:  # an attempt as long as the last one would not be done in time
                continue
            timed, why = None, []
            for spacing in (KNOT_SPACING_RAD, TIGHT_KNOT_SPACING_RAD):  # the tighter spline hugs the certified path
                knots = np.concatenate([_knots_ahead(previous.positions_rad[k:], previous.velocities_rad_s[k:],
                                                     spacing), _densified(path, spacing)[1:]])
                timed = time_parameterize_from_state(self.scene, knots, previous.velocities_rad_s[k],
                                                     self.options.validation, self.options.trajectory,
                                                     deadline=too_late, why=why)
                if timed is not None or time.perf_counter() > too_late:
                    break
            needed = time.perf_counter() - now
            if timed is None and (time.perf_counter() > too_late or why[-1:] == ["deadline"]):
                reason = "the replacement's FCL check did not finish before its switch time"
                continue
            if timed is None:
                reason = ("the spline from the switch state collides (FCL)" if why[-1:] == ["collides"]
                          else "no timing from the switch state within the limits")
                continue
            if self.motion_time_s() > t_k - SEND_MARGIN_S:
                reason = "the replacement was certified too late for its switch time"
                continue
            timed = Trajectory(timed.times_s + t_k, timed.positions_rad, timed.velocities_rad_s,
                               timed.accelerations_rad_s2, timed.method)
            timed.positions_rad[0] = previous.positions_rad[k]
            timed.velocities_rad_s[0] = previous.velocities_rad_s[k]
            return timed, knots, Join.VELOCITY, t_k
        return reason

    def _emit(self, timed: Trajectory, knots: np.ndarray, join: str, replaces_from_s: float | None, began: float,
              fallback: str | None = None, covered: int | None = None) -> None:
        """Hand on the chunk; ``covered``: how many of ``rows`` it goes through (all of them when None)."""
        self.timing_ms += (time.perf_counter() - began) * 1e3
        chunk = TrajectoryChunk(len(self.chunks), timed, knots, self.at_goal(knots[-1]),
                                (time.perf_counter() - self.began) * 1e3, join, replaces_from_s, fallback)
        self.chunks.append(chunk)
        self.sent_rows = len(self.rows) if covered is None else covered
        if self.first_sent is None:
            self.first_sent = time.perf_counter()
        if self.on_chunk is not None:
            self.on_chunk(chunk)

    def stopped_at(self) -> np.ndarray:
        return self.chunks[-1].waypoints[-1] if self.chunks else np.asarray(self.rows[0])


def _switch_candidates(trajectory: Trajectory, ahead: np.ndarray, speed: np.ndarray) -> list[int]:
    """Sample indices of ``trajectory`` to switch at, in the order to try: the earliest of ``ahead`` (the allowed
    ones, ascending), then in its final braking (``_braking_from_s``) the first allowed where the largest joint speed
    ``speed`` (S,; a fraction of its limit) has fallen to each of BRAKING_SWITCH_FRACTIONS of its value when the
    braking began (slower: a sharper turn ahead can still be timed; later: more time to certify)."""
    candidates = [int(ahead[0])]
    braking = int(np.searchsorted(trajectory.times_s, _braking_from_s(trajectory)))
    late = ahead[ahead >= braking]
    for fraction in BRAKING_SWITCH_FRACTIONS:
        below = late[speed[late] <= fraction * speed[min(braking, len(speed) - 1)]]
        if len(below) and int(below[0]) > candidates[-1]:
            candidates.append(int(below[0]))
    return candidates


def _braking_from_s(trajectory: Trajectory) -> float:
    """When ``trajectory``'s final slow-down to rest begins (s): the start of the last run of samples whose
    largest joint speed never rises again."""
    speed = np.max(np.abs(trajectory.velocities_rad_s), axis=1)
    rising = np.nonzero(np.diff(speed) > 0)[0]
    return float(trajectory.times_s[rising[-1] + 1] if len(rising) else trajectory.times_s[0])


def _knots_ahead(positions: np.ndarray, velocities: np.ndarray, spacing: float) -> np.ndarray:
    """Knots (k, dof) along a trajectory's samples ``positions`` (S, dof) from its state at the switch time (the
    first) to its end (the last): samples ``spacing`` rad apart and those at rest (the corners of a
    stop-at-waypoints profile), none closer than a quarter of the spacing to the previous knot."""
    knots = [positions[0]]
    for q, v in zip(positions[1:-1], velocities[1:-1], strict=True):
        gap = float(np.linalg.norm(q - knots[-1]))
        if gap >= spacing or (not np.any(v) and gap >= spacing / 4):
            knots.append(q)
    if len(knots) > 1 and np.linalg.norm(positions[-1] - knots[-1]) < spacing / 4:
        knots.pop()
    knots.append(positions[-1])
    return np.asarray(knots)


def _densified(rows: np.ndarray, spacing: float) -> np.ndarray:
    """``rows`` (T, dof) with points added along each straight edge so that none is longer than ``spacing`` rad
    (KNOT_SPACING_RAD: the rows as they are)."""
    if spacing >= KNOT_SPACING_RAD:
        return rows
    parts = [rows[:1]]
    for a, b in itertools.pairwise(rows):
        count = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        parts.append(a + np.linspace(0.0, 1.0, count + 1)[1:, None] * (b - a))
    return np.concatenate(parts)


def _turns(robot, q: np.ndarray) -> np.ndarray:
    """The shift (dof,) rad, whole turns on continuous joints and 0 elsewhere, that brings q (dof,) into [-π, π):
    q - shift is then within the limits, and exactly q where no turn is needed."""
    shift = np.zeros_like(q)
    cont = np.asarray(robot.continuous_joints, dtype=bool)
    shift[cont] = 2 * np.pi * np.floor((q[cont] + np.pi) / (2 * np.pi))
    return shift


def _committed_prefix(planner: Planner, start: np.ndarray, goal: np.ndarray, budget_s: float, deadline: float,
                      stop: Callable[[], bool] | None,
                      max_steps: int | None) -> tuple[np.ndarray | None, bool, list[str], StageTimings]:
    """The first chunk's rows (k, dof; FCL-certified, shortcut unless ``smooth`` is off) from a descent of
    ``budget_s``, whether they end at the goal, their edge labels and stage timings (ms); None when nothing is worth
    committing."""
    scene, opts = planner.scene, planner.options
    timings = StageTimings(descent=0.0, smooth=0.0, validate=0.0)
    descent = planner.descent if max_steps is None else Descent(
        scene, planner.cost, replace(opts.descent, max_steps=max_steps), planner.motion)
    with timings.timed(Stage.DESCENT):
        outcome = descent.run(start, goal, min(time.perf_counter() + budget_s, deadline), stop)
    progressing = ("reached", "deadline") if max_steps is None else ("reached", "deadline", "max_steps")
    if outcome.reason not in progressing or len(outcome.waypoints) < 2:
        return None, False, [], timings
    name = planner.cost.name
    rows, labels = outcome.waypoints, [name] * (len(outcome.waypoints) - 1)
    certified = np.ones(len(rows) - 1, dtype=bool)  # the descent checked each step as a whole edge
    if opts.smooth:
        with timings.timed(Stage.SMOOTH):
            short = shortcut(scene, rows, labels, opts.smoothing, planner.motion, time.perf_counter() + budget_s / 2,
                             stop, certified)
        rows, labels, certified = short.waypoints, short.labels, short.certified
    try:
        with timings.timed(Stage.VALIDATE):
            bad = first_invalid_edge(scene, rows, opts.validation, deadline, stop,
                                     certified=certified if same_steps(planner.motion, opts.validation) else None)
    except ValidationDeadline:
        return None, False, [], timings
    if bad is not None:
        rows, labels = rows[:bad + 1], labels[:bad]
    if len(rows) < 2:
        return None, False, [], timings
    return rows, outcome.reached and bad is None, list(labels), timings


def plan_streamed(scene: PlanningScene, options: PlanOptions, start, goal=None, goals=None,
                  stream: StreamOptions | None = None, stop: Callable[[], bool] | None = None,
                  on_chunk: Callable[[TrajectoryChunk], None] | None = None) -> StreamedPlan:
    """Plan from ``start`` to ``goal`` (dof,) or the best of ``goals`` (G, dof) (rad) within
    ``options.timeout_ms``, handing each time-parameterised chunk to ``on_chunk`` (in this thread) as it is
    certified. Raises InvalidConfigurationError as ``Planner.plan`` does; outcomes are statuses."""
    stream = stream or StreamOptions()
    began = time.perf_counter()
    deadline = began + options.timeout_ms / 1e3
    inner = replace(options, time_parameterize=False)
    planner = Planner(scene, inner)
    start_q, goal_set = planner._validated(start, goal, goals)
    robot = scene.robot
    chunker = _Chunker(scene, options, stream, began, goal_set, on_chunk)
    chunker.add(start_q[None])
    committed, labels, early_timings, reached, goal_index = start_q[None], [], StageTimings(), False, None
    if planner.descent is not None and not scene.collides(start_q):
        best = 0 if len(goal_set) == 1 else int(planner._goal_order(start_q, goal_set)[0])
        if not scene.collides(goal_set[best]):
            budget_s = min(stream.first_descent_ms / 1e3, 0.25 * options.timeout_ms / 1e3)
            rows, reached, labels, early_timings = _committed_prefix(planner, start_q, goal_set[best], budget_s,
                                                                     deadline, stop, stream.first_descent_steps)
            if rows is not None:
                committed = rows
                goal_index = best if reached else None
                chunker.add(rows[1:])
                chunker.send(edges=None if reached or not chunker.carry_velocity else stream.first_chunk_edges)
    if reached:
        result = _joined(planner, start_q, goal_set, committed, labels, None, early_timings, began, goal_index)
        return _finished(result, chunker, True)
    shift = _turns(robot, committed[-1])
    rest_from = committed[-1] - shift

    reported = [0]

    def on_rows(rows: np.ndarray) -> None:  # rows of the rest, in its frame; its first row is the join
        chunker.add((rows if reported[0] else rows[1:]) + shift)
        reported[0] += len(rows)
        if chunker.due():
            chunker.send(smooth=time.perf_counter() < deadline)

    left_ms = (deadline - time.perf_counter()) * 1e3
    if left_ms <= 0:
        rest = failed_plan(PlanStatus.TIMEOUT, Stage.FIRST_CHUNK, robot.dof,
                           "the deadline passed during the first chunk")
    else:
        rest = Planner(scene, replace(inner, timeout_ms=left_ms)).plan(rest_from, goal, goals, stop, on_rows)
    if rest.success:
        chunker.send(smooth=time.perf_counter() < deadline)
        result = _joined(planner, start_q, goal_set, committed, labels, rest, early_timings, began, shift=shift)
        return _finished(result, chunker, True)
    result = replace(rest, waypoints=np.zeros((0, robot.dof)), length_rad=0.0,
                     timings_ms=_merged(early_timings, rest.timings_ms, began))
    if len(committed) > 1:
        result.message = (f"{rest.message}; the first chunk ({chunker.sent_rows} waypoints) was sent before the rest "
                          f"failed").lstrip("; ")
    return _finished(result, chunker, False)


def _finished(result: PlanResult, chunker: _Chunker, reached: bool) -> StreamedPlan:
    timings = result.timings_ms
    timings.time_parameterize = round((timings.time_parameterize or 0.0) + chunker.timing_ms, 4)
    if chunker.chunks:
        timings.first_chunk = round(chunker.chunks[0].sent_after_ms, 4)
        if reached:
            result.trajectory = executed(chunker.chunks)
    reached = reached and (not chunker.chunks or chunker.chunks[-1].ends_at_goal)
    return StreamedPlan(result, chunker.chunks, reached, chunker.stopped_at())


def _merged(early: StageTimings, rest: StageTimings, began: float) -> StageTimings:
    """The two parts' stage times summed, ``total`` from ``began`` (perf_counter s)."""
    return replace(early.merged(rest).rounded(4), total=round((time.perf_counter() - began) * 1e3, 4))


def _joined(planner: Planner, start: np.ndarray, goal_set: np.ndarray, committed: np.ndarray, labels: list[str],
            rest: PlanResult | None, early_timings: dict, began: float, goal_index: int | None = None,
            shift: np.ndarray | None = None) -> PlanResult:
    """The whole plan: the committed rows, then the rest's (shifted by ``shift`` on continuous joints)."""
    if rest is None:
        waypoints, segments, planner_name, index, message = committed, labels, PlannerName.C2G, goal_index, ""
        rest_timings = StageTimings()
    else:
        waypoints = np.concatenate([committed, rest.waypoints[1:] + shift]) if len(committed) > 1 else rest.waypoints
        segments = labels + list(rest.segment_planners)
        planner_name, index, message, rest_timings = rest.planner, rest.goal_index, rest.message, rest.timings_ms
        if len(committed) > 1 and planner_name in _AFTER_DESCENT:
            planner_name = _AFTER_DESCENT[planner_name]
    predicted = None
    if planner.cost is not None and index is not None:
        predicted = float(planner.cost.cost(start[None], goal_set[index])[0])
    return PlanResult(PlanStatus.SUCCESS, planner_name, waypoints, index, path_length_rad(waypoints), predicted,
                      _merged(early_timings, rest_timings, began), {}, tuple(segments), rest is None, None, message)


def executed(chunks: list[TrajectoryChunk]) -> Trajectory:
    """The motion the chunks make together, as a controller executes them: each velocity join cuts the motion so
    far after its switch time (the switch sample is the new chunk's first), each join sample once."""
    parts: list[Trajectory] = []
    for chunk in chunks:
        t = chunk.trajectory
        if parts and chunk.replaces_from_s is not None:
            while parts and parts[-1].times_s[0] >= chunk.replaces_from_s:
                parts.pop()
            last = parts[-1]
            keep = last.times_s < chunk.replaces_from_s
            parts[-1] = Trajectory(last.times_s[keep], last.positions_rad[keep], last.velocities_rad_s[keep],
                                   last.accelerations_rad_s2[keep], last.method)
            parts.append(t)
        elif parts:
            parts.append(Trajectory(t.times_s[1:], t.positions_rad[1:], t.velocities_rad_s[1:],
                                    t.accelerations_rad_s2[1:], t.method))
        else:
            parts.append(t)
    methods = "+".join(dict.fromkeys(c.trajectory.method for c in chunks))
    return Trajectory(np.concatenate([p.times_s for p in parts]), np.concatenate([p.positions_rad for p in parts]),
                      np.concatenate([p.velocities_rad_s for p in parts]),
                      np.concatenate([p.accelerations_rad_s2 for p in parts]), methods)
