"""Stage 5: time parameterisation within the robot's joint velocity (rad/s) and acceleration (rad/s²) limits.

First choice: TOPP-RA (toppra) along a cubic spline through the waypoints, sampled so that no link point
moves more than the validation resolution between samples, every sample-to-sample motion checked with FCL.
The spline leaves the straight edges between waypoints; if any of its motions collides (or TOPP-RA fails),
the fallback follows the validated edges exactly, stopping at every waypoint with a synchronised
trapezoidal velocity profile per edge.
"""

from __future__ import annotations

import itertools

import numpy as np

from service.collision.motion import MotionResolution, check_motions_validated
from service.planner.result import Trajectory
from service.planner.scene import PlanningScene

_SAMPLE_MARGIN = 0.9  # samples are spaced at 90% of the validation resolution


def _step_displacement_m(scene: PlanningScene, positions: np.ndarray) -> np.ndarray:
    """Bound (S - 1,) on how far any link point moves between consecutive samples (m)."""
    return np.abs(np.diff(positions, axis=0)) @ scene.robot.joint_lever_arms_m


def _toppra(scene: PlanningScene, waypoints: np.ndarray, resolution: MotionResolution) -> Trajectory | None:
    import toppra
    import toppra.algorithm
    import toppra.constraint

    robot = scene.robot
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    path = toppra.SplineInterpolator(chord / chord[-1], waypoints)
    velocity = np.stack([-robot.velocity_limits_rad_s, robot.velocity_limits_rad_s], axis=1)
    acceleration = np.stack([-robot.acceleration_limits_rad_s2, robot.acceleration_limits_rad_s2], axis=1)
    constraints = [toppra.constraint.JointVelocityConstraint(velocity),
                   toppra.constraint.JointAccelerationConstraint(acceleration)]
    algorithm = toppra.algorithm.TOPPRA(constraints, path, parametrizer="ParametrizeConstAccel")
    trajectory = algorithm.compute_trajectory(0.0, 0.0)
    if trajectory is None:
        return None
    count = 64
    while True:
        times = np.linspace(0.0, trajectory.duration, count + 1)
        positions = trajectory(times)
        if _step_displacement_m(scene, positions).max() <= _SAMPLE_MARGIN * resolution.max_link_displacement_m:
            break
        count *= 2
    positions[0], positions[-1] = waypoints[0], waypoints[-1]
    if check_motions_validated(scene.exact, positions[:-1], positions[1:], resolution).any():
        return None
    velocities, accelerations = trajectory(times, 1), trajectory(times, 2)
    velocities[0] = velocities[-1] = 0.0
    # TOPP-RA holds the limits at its grid points only; between them the spline may exceed them slightly. Slowing
    # the whole motion down by s (t -> s t: v / s, a / s^2) brings every sample within them, positions unchanged.
    slowdown = max(1.0, float(np.max(np.abs(velocities) / robot.velocity_limits_rad_s)),
                   float(np.sqrt(np.max(np.abs(accelerations) / robot.acceleration_limits_rad_s2))))
    if slowdown > 1.0:
        times, velocities, accelerations = times * slowdown, velocities / slowdown, accelerations / slowdown ** 2
    return Trajectory(times, positions, velocities, accelerations, "toppra-spline")


def _edge_profile(delta: np.ndarray, velocity_limits: np.ndarray, acceleration_limits: np.ndarray):
    """Trapezoidal s(t) from 0 to 1 for the edge ``delta`` (dof,): (duration s, function t -> (s, ṡ, s̈))."""
    span = np.abs(delta)
    moving = span > 0
    v_max = float(np.min(velocity_limits[moving] / span[moving]))  # ds/dt bound keeping every joint in limits
    a_max = float(np.min(acceleration_limits[moving] / span[moving]))
    ramp = v_max / a_max
    if a_max * ramp * ramp >= 1.0:  # triangular: the peak speed is never reached
        ramp = float(np.sqrt(1.0 / a_max))
        v_peak, cruise = a_max * ramp, 0.0
    else:
        v_peak, cruise = v_max, (1.0 - a_max * ramp * ramp) / v_max
    duration = 2 * ramp + cruise

    def at(t: float) -> tuple[float, float, float]:
        if t < ramp:
            return 0.5 * a_max * t * t, a_max * t, a_max
        if t <= ramp + cruise:
            return 0.5 * a_max * ramp * ramp + v_peak * (t - ramp), v_peak, 0.0
        r = max(duration - t, 0.0)
        return 1.0 - 0.5 * a_max * r * r, a_max * r, -a_max
    return duration, at


def _stop_at_waypoints(scene: PlanningScene, waypoints: np.ndarray, resolution: MotionResolution) -> Trajectory:
    """Rest at every waypoint; along each straight edge a synchronised trapezoidal profile, sampled at the
    validation resolution, so the trajectory is exactly the validated path."""
    robot = scene.robot
    dof = robot.dof
    times, positions, velocities, accelerations = [0.0], [waypoints[0]], [np.zeros(dof)], [np.zeros(dof)]
    offset = 0.0
    for a, b in itertools.pairwise(waypoints):
        delta = b - a
        if not np.any(delta != 0):
            continue
        duration, at = _edge_profile(delta, robot.velocity_limits_rad_s, robot.acceleration_limits_rad_s2)
        moved = float(np.abs(delta) @ robot.joint_lever_arms_m)
        count = max(int(np.ceil(moved / (_SAMPLE_MARGIN * resolution.max_link_displacement_m))), 2)
        for t in np.linspace(0.0, duration, count + 1)[1:]:
            s, sd, sdd = at(float(t))
            times.append(offset + float(t))
            positions.append(a + min(s, 1.0) * delta)
            velocities.append(sd * delta)
            accelerations.append(sdd * delta)
        positions[-1], velocities[-1] = b.copy(), np.zeros(dof)
        offset += duration
    return Trajectory(np.array(times), np.array(positions), np.array(velocities), np.array(accelerations),
                      "stop-at-waypoints")


def time_parameterize(scene: PlanningScene, waypoints: np.ndarray, resolution: MotionResolution,
                      smooth: bool = True) -> Trajectory:
    """A trajectory through ``waypoints`` (T >= 2, dof) within the robot's limits; the TOPP-RA spline (FCL-checked)
    when ``smooth``, else (or when it fails) the stop-at-waypoints profile along the validated edges."""
    moving = np.concatenate([[True], np.linalg.norm(np.diff(waypoints, axis=0), axis=1) > 1e-12])
    waypoints = waypoints[moving] if moving.sum() >= 2 else waypoints
    if smooth and len(waypoints) >= 2:
        try:
            smooth = _toppra(scene, waypoints, resolution)
        except Exception:  # toppra raises plain exceptions on degenerate paths; the exact fallback always works
            smooth = None
        if smooth is not None:
            return smooth
    if len(waypoints) < 2:
        q = waypoints[:1]
        return Trajectory(np.zeros(1), q.copy(), np.zeros_like(q), np.zeros_like(q), "stop-at-waypoints")
    return _stop_at_waypoints(scene, waypoints, resolution)
