"""Compiled (numba: nopython, nogil, cached) twin of ``FastCollisionChecker``'s configuration check and of the adaptive
motion check (``service.collision.motion``), decision for decision.

The readable reference is the numpy path: ``FastCollisionChecker._check_chunk_reference`` (one configuration per
row) and ``motion._check_motions_reference`` (the adaptive march); ``tests/service/collision/test_check_kernels.py``
holds both equal on random inputs. A configuration is evaluated as there: table gaps of the table shapes, self
gaps of the self-collision pairs (bounding-sphere bound when far, exact axis distance when near); where neither
collides, grid bounds of every link sphere, the exact clearance (primitives, or the nearest cloud point) where the
grid's lower bound is below the sphere's need; the certified free step is min over components of gap / rate.

Inputs are three tuples built once per checker by ``kernel_inputs``:

- robot: chain (7 arrays, see ``geometry_kernels``), ``n_links``, ``sphere_link`` (S,) int64, ``sphere_local`` (S, 3),
  ``sphere_need`` (S,) (radius + contact epsilon, m), ``first_of_capsule``/``last_of_capsule`` (C,) int64,
  ``capsule_radii`` (C,), ``table_shapes`` (T,) int64, ``table_top`` (m; +inf without a table), ``pairs`` (P, 2) int64,
  ``pair_reach`` (P,), ``planar`` (sphere centres at z = 0 for the grid), ``contact_eps`` (m).
- world: grid ``values`` (nx, ny, nz) (nz = 1 for a 2-D grid), ``origin`` (3,), ``resolution``, ``band`` (m);
  primitives (kind, centre, size, yaw); ``cloud`` (N, 3) points (z = 0 in 2-D), ``point_radius`` (m),
  ``has_primitives``.
- levers: (dof, S) spheres, (dof, T) table, (dof, P) pairs (m per rad).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from service.collision.geometry_kernels import (
    _step_bound,
    capsule_pair_gap,
    chain_arrays,
    link_frames,
    primitive_arrays,
    primitive_clearance,
    sphere_centres,
)


@njit(cache=True, nogil=True)
def _rates(speed, levers, out):
    """out (K,) = speed (dof,) @ levers (dof, K): how fast each gap can close per unit t (m)."""
    for k in range(out.shape[0]):
        value = 0.0
        for d in range(speed.shape[0]):
            value += speed[d] * levers[d, k]
        out[k] = value


@njit(cache=True, nogil=True)
def _exact_clearance(x, y, z, world):
    """Exact signed clearance (m) of the point (x, y, z): primitives, else the nearest cloud point."""
    _, _, _, _, prim_kind, prim_centre, prim_size, prim_yaw, cloud, point_radius, has_primitives = world
    if has_primitives:
        return primitive_clearance(x, y, z, prim_kind, prim_centre, prim_size, prim_yaw)
    nearest = np.inf
    for p in range(cloud.shape[0]):
        dx, dy, dz = x - cloud[p, 0], y - cloud[p, 1], z - cloud[p, 2]
        nearest = min(nearest, dx * dx + dy * dy + dz * dz)
    return math.sqrt(nearest) - point_radius


@njit(cache=True, nogil=True, inline="always")
def _evaluate_into(q, rate_spheres, rate_table, rate_pairs, robot, world, work, gaps, record):
    """``_evaluate``; with ``record`` (a constant where inlined) the gaps (m) of a free q are also left in gaps: the
    table's (T,), the self pairs' (P,), then each sphere's clearance beyond its need (S,), in that order (what the
    step bounds divide by the rates)."""
    rotations, positions, centres, a, b = work
    (joint_kind, joint_parent, joint_child, joint_actuated, joint_rotation, joint_translation, joint_axis, _,
     sphere_link, sphere_local, sphere_need, first_of_capsule, last_of_capsule, capsule_radii, table_shapes,
     table_top, pairs, pair_reach, planar, contact_eps) = robot
    values, origin, resolution, band = world[0], world[1], world[2], world[3]
    link_frames(q, joint_kind, joint_parent, joint_child, joint_actuated, joint_rotation, joint_translation,
                joint_axis, rotations, positions)
    sphere_centres(rotations, positions, sphere_link, sphere_local, False, centres)
    step = np.inf
    for k in range(table_shapes.shape[0]):
        shape = table_shapes[k]
        gap = (min(centres[first_of_capsule[shape], 2], centres[last_of_capsule[shape], 2])
               - capsule_radii[shape] - table_top)
        if gap < contact_eps:
            return True, 0.0
        if record:
            gaps[k] = gap
        step = _step_bound(gap, rate_table[k], step)
    if pairs.shape[0]:
        for c in range(first_of_capsule.shape[0]):
            for x in range(3):
                a[c, x] = centres[first_of_capsule[c], x]
                b[c, x] = centres[last_of_capsule[c], x]
        for k in range(pairs.shape[0]):
            gap = capsule_pair_gap(a, b, pairs[k, 0], pairs[k, 1], pair_reach[k], capsule_radii, contact_eps)
            if gap < contact_eps:
                return True, 0.0
            if record:
                gaps[table_shapes.shape[0] + k] = gap
            step = _step_bound(gap, rate_pairs[k], step)
    inverse = 1.0 / resolution
    top_i, top_j, top_k = float(values.shape[0] - 1), float(values.shape[1] - 1), float(values.shape[2] - 1)
    for s in range(sphere_link.shape[0]):
        x, y, z = centres[s, 0], centres[s, 1], 0.0 if planar else centres[s, 2]
        # DistanceGrid.bounds: the nearest voxel (np.rint, clipped) and the distance to its centre
        si, sj, sk = (x - origin[0]) * inverse, (y - origin[1]) * inverse, (z - origin[2]) * inverse
        ci, cj, ck = min(max(np.rint(si), 0.0), top_i), min(max(np.rint(sj), 0.0), top_j), min(max(np.rint(sk), 0.0),
                                                                                              top_k)
        offset = math.sqrt((si - ci) ** 2 + (sj - cj) ** 2 + (sk - ck) ** 2) * resolution
        value = values[int(ci), int(cj), int(ck)]
        need = sphere_need[s]
        if value < band and value + offset < need:
            return True, 0.0
        lower = -np.inf if value <= -band else value - offset
        if lower < need:
            lower = _exact_clearance(x, y, z, world)
            if lower < need:
                return True, 0.0
        if record:
            gaps[table_shapes.shape[0] + pairs.shape[0] + s] = lower - need
        step = _step_bound(lower - need, rate_spheres[s], step)
    return False, step


_NO_GAPS = np.empty(0)


@njit(cache=True, nogil=True)
def _evaluate(q, rate_spheres, rate_table, rate_pairs, robot, world, work):
    """(colliding, certified free step) of one configuration q (dof,); the step is 0 when colliding. ``work``:
    scratch rotations (L, 3, 3), positions (L, 3), sphere centres (S, 3), capsule ends a, b (C, 3)."""
    return _evaluate_into(q, rate_spheres, rate_table, rate_pairs, robot, world, work, _NO_GAPS, False)


@njit(cache=True, nogil=True)
def gaps_at(q, rates, robot, world, work, gaps):
    """Whether q (dof,) collides; when free its gaps (T + P + S,) are left in ``gaps`` (``_evaluate_into``'s order),
    so that a march from q at any speed can take its first step without evaluating q again (``step_from_gaps``)."""
    return _evaluate_into(q, rates[0], rates[1], rates[2], robot, world, work, gaps, True)[0]


@njit(cache=True, nogil=True)
def step_from_gaps(gaps, rates):
    """The certified free step (units of t) of a free configuration with ``gaps`` (``gaps_at``) moving at ``rates``
    (``set_rates``): ``_evaluate``'s step, to the bit."""
    rate_spheres, rate_table, rate_pairs = rates
    n_table, n_pairs = rate_table.shape[0], rate_pairs.shape[0]
    step = np.inf
    for k in range(n_table):
        step = _step_bound(gaps[k], rate_table[k], step)
    for k in range(n_pairs):
        step = _step_bound(gaps[n_table + k], rate_pairs[k], step)
    for s in range(rate_spheres.shape[0]):
        step = _step_bound(gaps[n_table + n_pairs + s], rate_spheres[s], step)
    return step


@njit(cache=True, nogil=True)
def _buffers(robot, levers):
    """Scratch arrays of _evaluate (link rotations and positions, sphere centres, capsule ends) and the three
    rate arrays (m per unit t) that _rates fills, sized for ``robot`` and ``levers``."""
    n_links, spheres, capsules = robot[7], robot[8].shape[0], robot[11].shape[0]
    work = (np.empty((n_links, 3, 3)), np.empty((n_links, 3)), np.empty((spheres, 3)), np.empty((capsules, 3)),
            np.empty((capsules, 3)))
    rates = (np.empty(levers[0].shape[1]), np.empty(levers[1].shape[1]), np.empty(levers[2].shape[1]))
    return work, rates


@njit(cache=True, nogil=True)
def gap_buffer(robot):
    """An empty gaps array for ``gaps_at`` on ``robot`` (a kernel robot tuple): table shapes + self pairs + spheres."""
    return np.empty(robot[14].shape[0] + robot[16].shape[0] + robot[8].shape[0])


@njit(cache=True, nogil=True)
def check_configurations(q, speed, robot, world, levers):
    """Colliding flags (B,) and certified free steps (B,) (units of t) for q (B, dof) moving at |dq/dt| =
    speed (B, dof) rad per unit t (pass zeros for no step: the steps are then +inf where free)."""
    lever_spheres, lever_table, lever_pairs = levers
    work, (rate_spheres, rate_table, rate_pairs) = _buffers(robot, levers)
    colliding = np.zeros(q.shape[0], dtype=np.bool_)
    steps = np.zeros(q.shape[0])
    for row in range(q.shape[0]):
        _rates(speed[row], lever_spheres, rate_spheres)
        _rates(speed[row], lever_table, rate_table)
        _rates(speed[row], lever_pairs, rate_pairs)
        colliding[row], steps[row] = _evaluate(q[row], rate_spheres, rate_table, rate_pairs, robot, world, work)
    return colliding, steps


@njit(cache=True, nogil=True)
def set_rates(delta, speed, rates, levers):
    """rates (the three arrays of ``_buffers``) for a motion by delta (dof,) per unit t; ``speed`` (dof,) scratch."""
    for d in range(delta.shape[0]):
        speed[d] = abs(delta[d])
    _rates(speed, levers[0], rates[0])
    _rates(speed, levers[1], rates[1])
    _rates(speed, levers[2], rates[2])


@njit(cache=True, nogil=True)
def _march(q_from, delta, t, min_step, speed, q, rates, robot, world, levers, work):
    """March the segment q_from -> q_from + delta (both (dof,)) from ``t`` to 1 (units of t): evaluate, stop at the
    first colliding configuration, else step by max(certified free step, min_step) clipped at 1, evaluated last.
    (hit, t where it stopped, evaluated configurations); ``speed``, ``q`` (dof,) and ``rates`` are scratch."""
    set_rates(delta, speed, rates, levers)
    return march_rated(q_from, delta, t, min_step, q, rates, robot, world, work)


@njit(cache=True, nogil=True)
def march_rated(q_from, delta, t, min_step, q, rates, robot, world, work, end_free=False):
    """``_march`` with ``rates`` already set for delta (``set_rates``); with ``end_free`` (the end is known to be
    free, evaluated already) the same configurations up to the end, which is not evaluated again."""
    dof = q_from.shape[0]
    rate_spheres, rate_table, rate_pairs = rates
    evaluated = 0
    while True:
        if end_free and t >= 1.0:
            return False, 1.0, evaluated
        for d in range(dof):
            q[d] = q_from[d] + delta[d] * t
        hit, step = _evaluate(q, rate_spheres, rate_table, rate_pairs, robot, world, work)
        evaluated += 1
        if hit:
            return True, t, evaluated
        if t >= 1.0:
            return False, t, evaluated
        t = min(t + max(step, min_step), 1.0)


@njit(cache=True, nogil=True)
def adaptive_motions(q_from, delta, min_step, until, robot, world, levers):
    """Colliding flags (E,), evaluated configurations (E,) and the number of segments marched, for the segments
    q_from[e] -> q_from[e] + delta[e] (both (E, dof)) marched in order (``_march``, min_step (E,) in units of t).
    ``until``: 0 marches every segment, 1 stops after the first colliding one, 2 after the first free one (flags of
    segments not marched stay False)."""
    dof = q_from.shape[1]
    work, rates = _buffers(robot, levers)
    speed, q = np.empty(dof), np.empty(dof)
    colliding = np.zeros(q_from.shape[0], dtype=np.bool_)
    evaluated = np.zeros(q_from.shape[0], dtype=np.int64)
    for e in range(q_from.shape[0]):
        colliding[e], _, evaluated[e] = _march(q_from[e], delta[e], 0.0, min_step[e], speed, q, rates, robot,
                                               world, levers, work)
        if (until == 1 and colliding[e]) or (until == 2 and not colliding[e]):
            return colliding, evaluated, e + 1
    return colliding, evaluated, q_from.shape[0]


@njit(cache=True, nogil=True)
def _min_step(q_from, q_to, motion):
    """The motion resolution's step (units of t) for q_from -> q_to (both (dof,)): ``motion_step_counts``'s 1 / n;
    ``motion`` = (joint lever arms (dof,) m, max link displacement m, max joint step rad or <= 0 for none)."""
    lever_arms, max_displacement, max_joint_step = motion
    steps, biggest = 0.0, 0.0
    for d in range(q_from.shape[0]):
        moved = abs(q_to[d] - q_from[d])
        steps += moved * lever_arms[d]
        biggest = max(biggest, moved)
    steps /= max_displacement
    if max_joint_step > 0.0:
        steps = max(steps, biggest / max_joint_step)
    return 1.0 / max(math.ceil(steps - 1e-12), 1.0)


@njit(cache=True, nogil=True)
def march_motion(q_from, q_to, t, motion, robot, world, levers):
    """March the motion q_from -> q_to (both (dof,)) from ``t`` at the motion resolution's step (``_min_step``,
    ``motion`` as there) until a configuration is flagged or t = 1 is evaluated: (flagged, t, the step in units of
    t, evaluated configurations). ``march_path`` on the two-waypoint path, without its Python set-up."""
    dof = q_from.shape[0]
    work, rates = _buffers(robot, levers)
    speed, q, delta = np.empty(dof), np.empty(dof), np.empty(dof)
    for d in range(dof):
        delta[d] = q_to[d] - q_from[d]
    step = _min_step(q_from, q_to, motion)
    hit, t, evaluated = _march(q_from, delta, t, step, speed, q, rates, robot, world, levers, work)
    return hit, t, step, evaluated


@njit(cache=True, nogil=True)
def march_path(waypoints, min_step, edge, t, budget, robot, world, levers):
    """March the path's edges waypoints[e] -> waypoints[e + 1] (waypoints (E + 1, dof)) in order from edge ``edge``
    at ``t`` (``_march``, min_step (E,) in units of t), until a configuration is flagged or ``budget`` evaluations
    are spent. (flagged, edge, t, evaluated): flagged, the configuration at (edge, t) collides by the fast checker;
    else marching resumes at (edge, t) (edge = E: the whole path is certified free)."""
    dof = waypoints.shape[1]
    work, rates = _buffers(robot, levers)
    speed, q, delta = np.empty(dof), np.empty(dof), np.empty(dof)
    evaluated = 0
    edges = waypoints.shape[0] - 1
    while edge < edges:
        if evaluated >= budget:
            return False, edge, t, evaluated
        for d in range(dof):
            delta[d] = waypoints[edge + 1, d] - waypoints[edge, d]
        hit, t, count = _march(waypoints[edge], delta, t, min_step[edge], speed, q, rates, robot, world, levers,
                               work)
        evaluated += count
        if hit:
            return True, edge, t, evaluated
        edge, t = edge + 1, 0.0
    return False, edges, 0.0, evaluated


def kernel_robot(checker, contact_eps_m: float) -> tuple:
    """The kernels' robot tuple of ``checker`` (a FastCollisionChecker): it depends on the robot and options alone
    (the checker computes it once per robot)."""
    robot, caps, spheres = checker.robot, checker.capsules, checker.spheres
    chain = chain_arrays(robot.chain)
    table_top = np.inf if checker._table_top_z is None else float(checker._table_top_z)
    return (*chain, int(robot.chain.n_links), spheres.link_index.astype(np.int64),
            np.ascontiguousarray(spheres.centres_local_m, dtype=float),
            spheres.radii_m.astype(float) + contact_eps_m, spheres.first_of_capsule.astype(np.int64),
            spheres.last_of_capsule.astype(np.int64), caps.radii_m.astype(float),
            checker._table_shapes.astype(np.int64), table_top,
            np.ascontiguousarray(checker._self_pairs, dtype=np.int64).reshape(-1, 2),
            checker._pair_reach.astype(float), checker.dim == 2, float(contact_eps_m))


def kernel_inputs(checker, contact_eps_m: float) -> tuple[tuple, tuple, tuple] | None:
    """(robot, world, levers) tuples of ``checker`` (a FastCollisionChecker) for the kernels, or None where they do
    not apply (dense sphere-pair groups, a primitive of another dimension than the workspace's): the reference runs
    there. The robot tuple is the checker's ``_kernel_robot`` when it has one (else ``kernel_robot``)."""
    grid, obstacles = checker.grid, checker.obstacles
    if checker._large_groups or any(p.dim != checker.dim for p in obstacles.primitives):
        return None
    robot_tuple = getattr(checker, "_kernel_robot", None) or kernel_robot(checker, contact_eps_m)
    values = np.ascontiguousarray(grid.values, dtype=float)
    origin = np.zeros(3)
    origin[:checker.dim] = grid.origin_m
    cloud = np.zeros((len(obstacles.points_m), 3))
    if not obstacles.uses_primitives:
        cloud[:, :checker.dim] = obstacles.points_m[:, :checker.dim]
    world = (values.reshape(values.shape + (1,) * (3 - values.ndim)), origin, float(grid.resolution_m),
             float(grid.band_m), *primitive_arrays(obstacles.primitives), cloud, float(obstacles.point_radius_m),
             bool(obstacles.uses_primitives))
    levers = tuple(np.ascontiguousarray(checker._levers[k], dtype=float) for k in ("spheres", "table", "pairs"))
    return robot_tuple, world, levers
