"""Stage 5: time parameterisation within the robot's joint velocity (rad/s) and acceleration (rad/s²) limits.

First choice: TOPP-RA (toppra) along a cubic spline through the waypoints, sampled so that no link point
moves more than the validation resolution between samples, every sample-to-sample motion checked with FCL.
The spline leaves the straight edges between waypoints; if any of its motions collides (or TOPP-RA fails),
the fallback follows the validated edges exactly, stopping at every waypoint with a synchronised
trapezoidal velocity profile per edge.

``TrajectoryOptions`` scales the limits (a controller's speed override) and, with ``sample_interval_s``, samples the
trajectory at a fixed period instead (every straight motion between samples FCL-checked again for the spline).
"""

from __future__ import annotations

import functools
import itertools
import time
from dataclasses import dataclass

import numpy as np

from service.collision.motion import MotionResolution
from service.errors import C2GError
from service.planner.constant_acceleration import ConstantAccelerationTiming
from service.planner.result import Trajectory
from service.planner.scene import PlanningScene
from service.planner.validation import ValidationDeadline, first_invalid_edge

_SAMPLE_MARGIN = 0.9  # samples are spaced at 90% of the validation resolution


class InvalidTrajectoryOptionsError(C2GError, ValueError):
    """Trajectory options outside their ranges."""


@dataclass(frozen=True)
class TrajectoryOptions:
    """How a path is timed.

    velocity_scale, acceleration_scale: fractions in (0, 1] of the robot's joint velocity (rad/s) and acceleration
        (rad/s²) limits that the trajectory stays within.
    sample_interval_s: sample the trajectory every this many seconds (the last sample at its end; the
        stop-at-waypoints profile also keeps every waypoint), or None: samples spaced by link motion (at most 0.9 of
        the validation resolution apart).
    """

    velocity_scale: float = 1.0
    acceleration_scale: float = 1.0
    sample_interval_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("velocity_scale", "acceleration_scale"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise InvalidTrajectoryOptionsError(f"{name} must be in (0, 1]; got {value!r}")
        if self.sample_interval_s is not None and not 0.0 < self.sample_interval_s <= 10.0:
            raise InvalidTrajectoryOptionsError(f"sample_interval_s must be in (0, 10] s or None; got "
                                                f"{self.sample_interval_s!r}")

    def limits(self, robot) -> tuple[np.ndarray, np.ndarray]:
        """The scaled velocity (dof,) rad/s and acceleration (dof,) rad/s² limits of ``robot``."""
        return (robot.velocity_limits_rad_s * self.velocity_scale,
                robot.acceleration_limits_rad_s2 * self.acceleration_scale)


def warm_up() -> float:
    """Import toppra (and what it imports, about 1.5 s) now rather than in a first plan's deadline; seconds taken."""
    began = time.perf_counter()
    import toppra.algorithm
    import toppra.constraint  # noqa: F401
    return time.perf_counter() - began


def _step_displacement_m(scene: PlanningScene, positions: np.ndarray) -> np.ndarray:
    """Bound (S - 1,) on how far any link point moves between consecutive samples (m)."""
    return np.abs(np.diff(positions, axis=0)) @ scene.robot.joint_lever_arms_m


def _collides(scene: PlanningScene, positions: np.ndarray, resolution: MotionResolution,
              deadline: float | None = None) -> bool:
    """Whether any straight motion between consecutive samples (S, dof) collides under FCL (asked only where the
    compiled fast checker flags a configuration: the same answer as FCL alone, see validation.py); raises
    ValidationDeadline past ``deadline`` (perf_counter s)."""
    return first_invalid_edge(scene, positions, resolution, deadline) is not None


@functools.lru_cache(maxsize=64)
def _cached_constraints(v_limits: tuple[float, ...], a_limits: tuple[float, ...]) -> tuple:
    import toppra.constraint

    return (toppra.constraint.JointVelocityConstraint(np.stack([-np.array(v_limits), v_limits], axis=1)),
            toppra.constraint.JointAccelerationConstraint(np.stack([-np.array(a_limits), a_limits], axis=1)))


def _limit_constraints(v_limits: np.ndarray, a_limits: np.ndarray) -> list:
    """TOPP-RA's joint velocity and acceleration constraints (read only, shared by every plan with these limits:
    building them costs about 1.5 ms, most of it formatting the limits for toppra's log)."""
    return list(_cached_constraints(tuple(map(float, v_limits)), tuple(map(float, a_limits))))


def _toppra(scene: PlanningScene, waypoints: np.ndarray, resolution: MotionResolution,
            timing: TrajectoryOptions, deadline: float | None = None) -> Trajectory | None:
    import toppra
    import toppra.algorithm
    import toppra.constraint

    robot = scene.robot
    v_limits, a_limits = timing.limits(robot)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    path = toppra.SplineInterpolator(chord / chord[-1], waypoints)
    algorithm = toppra.algorithm.TOPPRA(_limit_constraints(v_limits, a_limits), path)
    algorithm.compute_parameterization(0.0, 0.0)
    data = algorithm.problem_data
    if data.return_code != toppra.algorithm.ParameterizationReturnCode.Ok:
        return None
    trajectory = ConstantAccelerationTiming(path, data.gridpoints, data.sd_vec)
    if timing.sample_interval_s is not None:
        return _resampled_spline(scene, trajectory, waypoints, resolution, timing, v_limits, a_limits, deadline)
    count = 64
    while True:
        times = np.linspace(0.0, trajectory.duration, count + 1)
        positions = trajectory.positions(times)
        if _step_displacement_m(scene, positions).max() <= _SAMPLE_MARGIN * resolution.max_link_displacement_m:
            break
        count *= 2
    positions[0], positions[-1] = waypoints[0], waypoints[-1]
    if _collides(scene, positions, resolution, deadline):
        return None
    velocities, accelerations = trajectory.derivatives(times)
    velocities[0] = velocities[-1] = 0.0
    # TOPP-RA holds the limits at its grid points only; between them the spline may exceed them slightly. Slowing
    # the whole motion down by s (t -> s t: v / s, a / s^2) brings every sample within them, positions unchanged.
    return _slowed(times, positions, velocities, accelerations, v_limits, a_limits)


def _slowed(times, positions, velocities, accelerations, v_limits, a_limits) -> Trajectory:
    """The samples slowed down uniformly (t -> s t: v / s, a / s²) until every one is within the limits."""
    slowdown = max(1.0, float(np.max(np.abs(velocities) / v_limits)),
                   float(np.sqrt(np.max(np.abs(accelerations) / a_limits))))
    if slowdown > 1.0:
        times, velocities, accelerations = times * slowdown, velocities / slowdown, accelerations / slowdown ** 2
    return Trajectory(times, positions, velocities, accelerations, "toppra-spline")


def _resampled_spline(scene, trajectory, waypoints, resolution, timing, v_limits, a_limits,
                      deadline: float | None = None) -> Trajectory | None:
    """TOPP-RA's spline sampled every ``timing.sample_interval_s`` (and at its end): first checked with FCL at the
    validation resolution (fine samples), then each straight motion between the coarse samples (what a controller
    interpolating linearly would follow); None when either collides."""
    duration = trajectory.duration
    count = 64
    while True:
        fine = trajectory.positions(np.linspace(0.0, duration, count + 1))
        if _step_displacement_m(scene, fine).max() <= _SAMPLE_MARGIN * resolution.max_link_displacement_m:
            break
        count *= 2
    fine[0], fine[-1] = waypoints[0], waypoints[-1]
    if _collides(scene, fine, resolution, deadline):
        return None
    # the slowdown that brings the spline within the limits (dense probe), so the samples are timing's interval apart
    probe_velocities, probe_accelerations = trajectory.derivatives(np.linspace(0.0, duration, 4 * count + 1))
    slowdown = max(1.0, float(np.max(np.abs(probe_velocities) / v_limits)),
                   float(np.sqrt(np.max(np.abs(probe_accelerations) / a_limits))))
    times = np.arange(0.0, duration, timing.sample_interval_s / slowdown)
    times = np.append(times[times < duration - 1e-9], duration)
    positions, velocities, accelerations = trajectory.state(times)
    positions[0], positions[-1] = waypoints[0], waypoints[-1]
    if _collides(scene, positions, resolution, deadline):
        return None
    velocities[0] = velocities[-1] = 0.0
    times, velocities, accelerations = times * slowdown, velocities / slowdown, accelerations / slowdown ** 2
    return _slowed(times, positions, velocities, accelerations, v_limits, a_limits)


def _path_bounds(delta: np.ndarray, velocity_limits: np.ndarray,
                 acceleration_limits: np.ndarray) -> tuple[float, float]:
    """Bounds on ṡ (1/s) and s̈ (1/s²) along the edge ``delta`` (dof,) from s = 0 to 1 that keep every joint within
    its limits."""
    span = np.abs(delta)
    moving = span > 0
    return (float(np.min(velocity_limits[moving] / span[moving])),
            float(np.min(acceleration_limits[moving] / span[moving])))


def _edge_profile(delta: np.ndarray, velocity_limits: np.ndarray, acceleration_limits: np.ndarray):
    """Trapezoidal s(t) from 0 to 1 for the edge ``delta`` (dof,): (duration s, function t (n,) -> (s, ṡ, s̈) (n,)
    each)."""
    v_max, a_max = _path_bounds(delta, velocity_limits, acceleration_limits)
    ramp = v_max / a_max
    if a_max * ramp * ramp >= 1.0:  # triangular: the peak speed is never reached
        ramp = float(np.sqrt(1.0 / a_max))
        v_peak, cruise = a_max * ramp, 0.0
    else:
        v_peak, cruise = v_max, (1.0 - a_max * ramp * ramp) / v_max
    duration = 2 * ramp + cruise

    def at(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rising, cruising = t < ramp, t <= ramp + cruise
        r = np.maximum(duration - t, 0.0)
        s = np.where(rising, 0.5 * a_max * t * t, np.where(cruising, 0.5 * a_max * ramp * ramp + v_peak * (t - ramp),
                                                           1.0 - 0.5 * a_max * r * r))
        sd = np.where(rising, a_max * t, np.where(cruising, v_peak, a_max * r))
        sdd = np.where(rising, a_max, np.where(cruising, 0.0, -a_max))
        return s, sd, sdd
    return duration, at


@dataclass(frozen=True)
class SlowApproach:
    """A slow approach to a trajectory's end: the last ``share`` (0, 1) of its last edge (as a fraction of that
    edge) is covered at a low speed, chosen so that the whole trajectory lasts at least ``min_duration_s`` (the
    speed no lower than ``min_speed`` of the edge's top speed, and never above it); then it brakes to rest. A
    streamed chunk that does not end at the goal ends this way, so that a rest planned late can still take over
    from a moving state (``service.planner.streaming``)."""

    share: float
    min_duration_s: float
    min_speed: float = 0.1

    def __post_init__(self) -> None:
        if not (0.0 < self.share < 1.0 and 0.0 < self.min_speed <= 1.0):
            raise InvalidTrajectoryOptionsError(f"a slow approach needs share in (0, 1) and min_speed in (0, 1]; got "
                                                f"{self.share!r}, {self.min_speed!r}")


def _phased_profile(phases: list[tuple[float, float]]):
    """s(t) from rest at s = 0 through ``phases`` (duration s, constant ṡ̇ 1/s²) in order: (duration s, function
    t (n,) -> (s, ṡ, s̈) (n,) each)."""
    durations = np.array([d for d, _ in phases], dtype=np.float64)
    accels = np.array([a for _, a in phases], dtype=np.float64)
    starts = np.concatenate([[0.0], np.cumsum(durations)])
    sd0 = np.concatenate([[0.0], np.cumsum(accels * durations)])[:-1]
    s0 = np.concatenate([[0.0], np.cumsum(sd0 * durations + 0.5 * accels * durations ** 2)])[:-1]

    def at(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        i = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(phases) - 1)
        tau = np.clip(t - starts[i], 0.0, durations[i])
        sd = np.maximum(sd0[i] + accels[i] * tau, 0.0)
        return s0[i] + sd0[i] * tau + 0.5 * accels[i] * tau * tau, sd, accels[i]
    return float(starts[-1]), at


def _slow_approach_profile(delta: np.ndarray, velocity_limits: np.ndarray, acceleration_limits: np.ndarray,
                           approach: SlowApproach, before_s: float):
    """``_edge_profile``'s (duration, function) for a last edge ``delta`` (dof,) that covers its last
    ``approach.share`` slowly (see SlowApproach; ``before_s``: the trajectory's time before this edge): accelerate,
    cruise where the top speed is reached, slow down to the approach speed, hold it, brake to rest; every phase at
    the edge's acceleration bound. The approach speed is the highest that makes the trajectory last
    ``approach.min_duration_s`` (bisection), or None when even the plain profile lasts that long."""
    v_max, a_max = _path_bounds(delta, velocity_limits, acceleration_limits)
    fast_end = 1.0 - approach.share

    def phases(v_slow: float) -> list[tuple[float, float]]:
        v_slow = min(v_slow, float(np.sqrt(2 * a_max * approach.share)))  # room to brake from it within the share
        v_peak = min(v_max, float(np.sqrt(a_max * fast_end + 0.5 * v_slow * v_slow)))
        v_slow = min(v_slow, v_peak)
        cruise = (fast_end - (2 * v_peak * v_peak - v_slow * v_slow) / (2 * a_max)) / v_peak
        hold = (approach.share - v_slow * v_slow / (2 * a_max)) / v_slow
        return [(v_peak / a_max, a_max), (max(cruise, 0.0), 0.0), ((v_peak - v_slow) / a_max, -a_max),
                (max(hold, 0.0), 0.0), (v_slow / a_max, -a_max)]

    def duration(v_slow: float) -> float:
        (t1, _), (t2, _), (t3, _), (t4, _), (t5, _) = phases(v_slow)
        return t1 + t2 + t3 + t4 + t5

    plain, _ = _edge_profile(delta, velocity_limits, acceleration_limits)
    need = approach.min_duration_s - before_s
    if plain >= need:
        return None
    low, high = approach.min_speed * v_max, v_max
    if duration(low) > need:
        while high - low > 1e-9 * v_max:  # the duration falls as the approach speed rises
            middle = 0.5 * (low + high)
            low, high = (middle, high) if duration(middle) > need else (low, middle)
    return _phased_profile(phases(low))


APPROACH_SAMPLE_S = 0.02  # a slow approach's samples are at most this far apart in time


def _even_along(at, duration: float, count: int) -> np.ndarray:
    """Times (n,) in (0, duration] where the profile ``at`` passes s = k / count, k = 1..count, with more added so
    that none is more than APPROACH_SAMPLE_S after the previous one; the last is ``duration``."""
    fine = np.linspace(0.0, duration, 32 * count + 1)
    s, _, _ = at(fine)
    marks = np.interp(np.linspace(0.0, 1.0, count + 1)[1:-1], np.maximum.accumulate(s), fine)
    ends = np.concatenate([marks, [duration]])
    gaps = np.diff(np.concatenate([[0.0], ends]))
    pieces = np.maximum(np.ceil(gaps / APPROACH_SAMPLE_S).astype(np.int64), 1)  # each gap split evenly
    gap = np.repeat(np.arange(len(ends)), pieces)
    k = np.arange(len(gap)) - np.repeat(np.cumsum(pieces) - pieces, pieces) + 1  # 1..pieces within each gap
    times = ends[gap] - gaps[gap] * (1.0 - k / pieces[gap])
    times[np.cumsum(pieces) - 1] = ends  # each gap's end exactly
    return np.unique(times[times > 0.0])


def _stop_at_waypoints(scene: PlanningScene, waypoints: np.ndarray, resolution: MotionResolution,
                       timing: TrajectoryOptions | None = None, approach: SlowApproach | None = None) -> Trajectory:
    """Rest at every waypoint; along each straight edge a synchronised trapezoidal profile, sampled at the
    validation resolution (or every ``timing.sample_interval_s``, each waypoint kept), so the trajectory is exactly
    the validated path. With ``approach`` the last edge ends with a slow approach (``SlowApproach``)."""
    robot = scene.robot
    dof = robot.dof
    timing = timing or TrajectoryOptions()
    v_limits, a_limits = timing.limits(robot)
    times, positions = [np.zeros(1)], [waypoints[:1].astype(np.float64)]
    velocities, accelerations = [np.zeros((1, dof))], [np.zeros((1, dof))]
    offset = 0.0
    last = max((i for i, (a, b) in enumerate(itertools.pairwise(waypoints)) if np.any(b != a)), default=-1)
    for index, (a, b) in enumerate(itertools.pairwise(waypoints)):
        delta = b - a
        if not np.any(delta != 0):
            continue
        profile = None
        if approach is not None and index == last:
            profile = _slow_approach_profile(delta, v_limits, a_limits, approach, offset)
        duration, at = profile or _edge_profile(delta, v_limits, a_limits)
        if timing.sample_interval_s is None:
            moved = float(np.abs(delta) @ robot.joint_lever_arms_m)
            count = max(int(np.ceil(moved / (_SAMPLE_MARGIN * resolution.max_link_displacement_m))), 2)
            edge_times = np.linspace(0.0, duration, count + 1)[1:]
            if profile is not None:  # evenly spaced along the edge, and at most APPROACH_SAMPLE_S apart in time
                edge_times = _even_along(at, duration, count)
        else:  # the global grid k * interval inside this edge, and the edge's end
            first = int(np.floor(offset / timing.sample_interval_s)) + 1
            grid = np.arange(first, np.ceil((offset + duration) / timing.sample_interval_s) + 1)
            grid = grid * timing.sample_interval_s - offset
            edge_times = np.append(grid[(grid > 1e-9) & (grid < duration - 1e-9)], duration)
        s, sd, sdd = at(edge_times)
        times.append(offset + edge_times)
        edge_positions = a + np.minimum(s, 1.0)[:, None] * delta
        edge_velocities = sd[:, None] * delta
        edge_positions[-1], edge_velocities[-1] = b, 0.0
        positions.append(edge_positions)
        velocities.append(edge_velocities)
        accelerations.append(sdd[:, None] * delta)
        offset += duration
    return Trajectory(np.concatenate(times), np.concatenate(positions), np.concatenate(velocities),
                      np.concatenate(accelerations), "stop-at-waypoints")


def time_parameterize(scene: PlanningScene, waypoints: np.ndarray, resolution: MotionResolution,
                      smooth: bool = True, timing: TrajectoryOptions | None = None,
                      deadline: float | None = None, approach: SlowApproach | None = None) -> Trajectory:
    """A trajectory through ``waypoints`` (T >= 2, dof) from rest to rest within the robot's limits (scaled by
    ``timing``); the TOPP-RA spline (FCL-checked) when ``smooth``, else (or when it fails, or its check is not done
    by ``deadline``, perf_counter s) the stop-at-waypoints profile along the validated edges, its last edge ending
    with ``approach`` where given."""
    timing = timing or TrajectoryOptions()
    moving = np.concatenate([[True], np.linalg.norm(np.diff(waypoints, axis=0), axis=1) > 1e-12])
    waypoints = waypoints[moving] if moving.sum() >= 2 else waypoints
    if smooth and len(waypoints) >= 2:
        try:
            smooth = _toppra(scene, waypoints, resolution, timing, deadline)
        except Exception:  # toppra raises plain exceptions on degenerate paths; the exact fallback always works
            smooth = None
        if smooth is not None:
            return smooth
    if len(waypoints) < 2:
        q = waypoints[:1]
        return Trajectory(np.zeros(1), q.copy(), np.zeros_like(q), np.zeros_like(q), "stop-at-waypoints")
    return _stop_at_waypoints(scene, waypoints, resolution, timing, approach)


# TOPP-RA holds the limits at its grid points only, and the start velocity cannot be slowed down afterwards: it
# runs with fractions of the (velocity, acceleration) limits (a joint's velocity limit no lower than its start
# speed), first these, then lowered by each try's excess over the limits, until every sample is within them.
_CONTINUE_SCALES = (0.98, 0.97)
_CONTINUE_TRIES = 4
_GRID_PER_KNOT = 8  # TOPP-RA grid points per spline piece (between 40 and 120 in all): its time grows with them


FROM_STATE_FAILURES = ("no_path", "limits", "no_timing", "collides", "deadline")
"""Why ``time_parameterize_from_state`` found no trajectory: the knots do not move; the start velocity or every
timing TOPP-RA found leaves the limits; TOPP-RA found none (the start too fast for the path ahead); the spline
collides (FCL); its check was not done by the deadline."""


def time_parameterize_from_state(scene: PlanningScene, knots: np.ndarray, start_velocity: np.ndarray,
                                 resolution: MotionResolution, timing: TrajectoryOptions | None = None,
                                 deadline: float | None = None, why: list[str] | None = None) -> Trajectory | None:
    """A TOPP-RA spline through ``knots`` (K >= 2, dof) rad that starts at ``knots[0]`` moving with
    ``start_velocity`` (dof,) rad/s and ends at rest at ``knots[-1]`` (times from 0 s): the first sample is exactly
    (knots[0], start_velocity), every sample within the (scaled) limits, every motion between samples FCL-checked.
    None when TOPP-RA finds no such timing (the start velocity too fast for the path's curvature ahead), a sample
    is outside the limits, the spline collides, or its check is not done by ``deadline`` (perf_counter s). The
    spline leaves the start along ``start_velocity``; there is no stop-at-waypoints fallback (it starts moving).
    ``why`` (a list), where given, gets the reason for a None: one of FROM_STATE_FAILURES."""
    def failed(reason: str) -> None:
        if why is not None:
            why.append(reason)

    timing = timing or TrajectoryOptions()
    knots = np.asarray(knots, dtype=np.float64)
    start_velocity = np.asarray(start_velocity, dtype=np.float64)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(knots, axis=0), axis=1) > 1e-9])
    knots = knots[keep]
    if len(knots) < 2:
        failed("no_path")
        return None
    v_limits, a_limits = timing.limits(scene.robot)
    if np.any(np.abs(start_velocity) > v_limits + 1e-9):
        failed("limits")
        return None
    try:
        v_scale, a_scale = _CONTINUE_SCALES
        for _ in range(_CONTINUE_TRIES):
            v_within = np.minimum(np.maximum(v_limits * v_scale, np.abs(start_velocity)), v_limits)
            timed = _toppra_from_state(knots, start_velocity, v_within, a_limits * a_scale, scene, resolution,
                                       timing.sample_interval_s)
            if timed is None:
                failed("no_timing")
                return None
            times, positions, velocities, accelerations, dense = timed
            v_excess = float(np.max(np.abs(velocities) / v_limits))
            a_excess = float(np.max(np.abs(accelerations) / a_limits))
            if v_excess <= 1.0 + 1e-9 / v_limits.max() and a_excess <= 1.0 + 1e-9 / a_limits.max():
                break
            v_scale *= min(1.0, 0.998 / v_excess)
            a_scale *= min(1.0, 0.995 / a_excess)
        else:
            failed("limits")
            return None
    except Exception:  # toppra raises plain exceptions on degenerate paths
        failed("no_timing")
        return None
    try:
        checked = (dense,) if timing.sample_interval_s is None else (dense, positions)
        if any(_collides(scene, path, resolution, deadline) for path in checked):
            failed("collides")
            return None
    except ValidationDeadline:
        failed("deadline")
        return None
    return Trajectory(times, positions, velocities, accelerations, "toppra-spline")


def _toppra_from_state(knots, start_velocity, v_limits, a_limits, scene, resolution, sample_interval_s):
    """(times, positions, velocities, accelerations, dense positions for the FCL check) of TOPP-RA along the
    spline through ``knots`` that leaves knots[0] with ``start_velocity`` (its derivative there is
    start_velocity / ṡ0), or None where TOPP-RA fails. TOPP-RA's path velocities at its grid points are timed
    with constant path acceleration between them (``ConstantAccelerationTiming``)."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(knots, axis=0), axis=1))])
    length = chord[-1]
    speed = float(np.linalg.norm(start_velocity))
    if speed > 1e-12:  # dq/ds at s = 0 along the velocity, |dq/ds| = the chord length; ṡ0 = speed / length
        end = (2, np.zeros_like(start_velocity)) if len(knots) == 2 else "not-a-knot"
        bc, sd_start = ((1, start_velocity / speed * length), end), speed / length
    else:
        bc, sd_start = "not-a-knot", 0.0
    path = toppra.SplineInterpolator(chord / length, knots, bc_type=bc)
    pieces = int(np.clip(_GRID_PER_KNOT * (len(knots) - 1), 40, 120))
    grid = np.interp(np.linspace(0.0, len(knots) - 1, pieces + 1), np.arange(len(knots)), chord / length)
    algorithm = toppra.algorithm.TOPPRA(_limit_constraints(v_limits, a_limits), path, gridpoints=grid)
    _, sd, _ = algorithm.compute_parameterization(sd_start, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        return None
    sd = np.maximum(sd, 0.0)
    sd[0] = sd_start
    if np.any(sd[:-1] + sd[1:] <= 0):
        return None
    timed = ConstantAccelerationTiming(path, grid, sd)
    duration, state = timed.duration, timed.state

    count = 64
    while True:
        times = np.linspace(0.0, duration, count + 1)
        dense, velocities, accelerations = state(times)
        if _step_displacement_m(scene, dense).max() <= _SAMPLE_MARGIN * resolution.max_link_displacement_m:
            break
        count *= 2
    dense[0], dense[-1] = knots[0], knots[-1]
    positions = dense.copy()
    if sample_interval_s is not None:
        times = np.arange(0.0, duration, sample_interval_s)
        times = np.append(times[times < duration - 1e-9], duration)
        positions, velocities, accelerations = state(times)
        positions[0], positions[-1] = knots[0], knots[-1]
    velocities[0], velocities[-1] = start_velocity, 0.0
    return times, positions, velocities, accelerations, dense
