"""Compiled (numba, nopython, cached) kernels of the dynamic-roadmap labeller: the per-edge hot loop.

The readable numpy twin of every kernel is ``service.roadmap.reference``; property tests hold the two equal.
``self_table_motion_pass`` (the self/table check of extra-vertex edges) is the twin of the service's own adaptive
motion check (``service.collision.motion`` with ``FastCollisionChecker``), which is its reference.
Array layouts (all C-contiguous; float64 unless noted):

- chain: ``joint_kind`` (J,) int64 (0 fixed, 1 revolute/continuous, 2 prismatic), ``joint_parent``/``joint_child``
  (J,) int64 link indices, ``joint_actuated`` (J,) int64 (-1 fixed), ``joint_rotation`` (J, 3, 3),
  ``joint_translation`` (J, 3), ``joint_axis`` (J, 3); ``n_links``.
- spheres: ``sphere_link`` (S,) int64, ``sphere_local`` (S, 3) link-frame centres, ``sphere_need`` (S,): the
  clearance a sphere centre needs to be free (its radius + contact epsilon + a float margin).
- grid: ``values`` (nx, ny, nz) clearances at voxel centres clamped at ``band`` (a 2-D workspace: nz = 1 at z = 0),
  ``origin`` (3,), ``resolution``; bounds as ``service.collision.distance_grid.DistanceGrid``.
- primitives: ``prim_kind`` (P,) int64 (0 box, 1 sphere, 2 cylinder, 3 circle), ``prim_centre`` (P, 3),
  ``prim_size`` (P, 3) (box: edge lengths; sphere/circle: radius, -, -; cylinder: radius, height, -),
  ``prim_yaw`` (P, 2) (cos, sin) of a box's yaw; formulas as ``service.workspace.primitives``.

Edge statuses: FREE, or why it is blocked (BLOCKED_ENDPOINT, BLOCKED_HIT, BLOCKED_GRAZE, BLOCKED_BUDGET,
BLOCKED_UNCERTAIN): see ``edge_pass``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from service.collision.geometry_kernels import (
    _step_bound,
    capsule_pair_gap,
    link_frames,
    primitive_clearance,
    sphere_centres,
)

FREE = 0
BLOCKED_ENDPOINT = 1  # an end vertex collides
BLOCKED_HIT = 2  # a configuration on the edge collides (exact clearance below the need)
BLOCKED_GRAZE = 3  # every evaluated configuration is free but the cover would not close above the floor
BLOCKED_BUDGET = 4  # the evaluation budget per edge ran out before the cover closed
BLOCKED_UNCERTAIN = 5  # no exact clearance available (point clouds) and the grid bounds were inconclusive
STATUS_NAMES = ("free", "endpoint", "hit", "graze", "budget", "uncertain")


@njit(cache=True, nogil=True)
def grid_values(shape, origin, resolution, band, prim_kind, prim_centre, prim_size, prim_yaw):
    """Exact clearances at every voxel centre (nx, ny, nz), clamped at ``band`` (np.inf: unclamped)."""
    values = np.empty((shape[0], shape[1], shape[2]))
    for i in range(shape[0]):
        x = origin[0] + i * resolution
        for j in range(shape[1]):
            y = origin[1] + j * resolution
            for k in range(shape[2]):
                z = origin[2] + k * resolution
                values[i, j, k] = min(primitive_clearance(x, y, z, prim_kind, prim_centre, prim_size, prim_yaw),
                                      band)
    return values


@njit(cache=True, nogil=True, inline="always")
def _nearest(coordinate, origin, resolution, top):
    """Nearest voxel index along one axis (clipped to the grid) and the query's offset from it, in voxels."""
    scaled = (coordinate - origin) / resolution
    cell = math.floor(scaled + 0.5)
    cell = min(max(cell, 0.0), float(top))
    return int(cell), scaled - cell


@njit(cache=True, nogil=True, inline="always")
def grid_bounds(x, y, z, values, origin, resolution, band):
    """(lower, upper) bounds on the clearance at (x, y, z): the nearest voxel's value -/+ the distance to it."""
    i, rx = _nearest(x, origin[0], resolution, values.shape[0] - 1)
    j, ry = _nearest(y, origin[1], resolution, values.shape[1] - 1)
    k, rz = _nearest(z, origin[2], resolution, values.shape[2] - 1)
    offset = math.sqrt(rx * rx + ry * ry + rz * rz) * resolution
    value = values[i, j, k]
    upper = np.inf if value >= band else value + offset
    return value - offset, upper


@njit(cache=True, nogil=True, inline="always")
def settle_sphere(x, y, z, need, exact_band, values, origin, resolution, band, has_exact, prim_kind, prim_centre,
                  prim_size, prim_yaw):
    """Best known lower bound on one sphere centre's clearance, or -inf when it may collide and cannot be settled.

    The grid's lower bound, replaced by the exact clearance when the bound is below ``need + exact_band`` and
    exact clearances exist. Without them a bound below ``need`` returns -inf (blocked, never free)."""
    lower, _ = grid_bounds(x, y, z, values, origin, resolution, band)
    if lower >= need + exact_band:
        return lower
    if has_exact:
        return primitive_clearance(x, y, z, prim_kind, prim_centre, prim_size, prim_yaw)
    if lower >= need:
        return lower
    return -np.inf


@njit(cache=True, nogil=True)
def vertex_pass(vertex_centres, sphere_need, exact_band, values, origin, resolution, band, has_exact, prim_kind,
                prim_centre, prim_size, prim_yaw):
    """Per vertex and sphere, the best lower bound on the clearance (V, S), and vertex free flags (V,).

    vertex_centres (V, S, 3) float32. A vertex is free when every sphere's bound reaches its need; the scan of a
    vertex stops at its first colliding sphere (the rest of its row is then left at -inf)."""
    count, spheres = vertex_centres.shape[0], vertex_centres.shape[1]
    bounds = np.full((count, spheres), -np.inf)
    free = np.ones(count, dtype=np.bool_)
    for v in range(count):
        for s in range(spheres):
            value = settle_sphere(float(vertex_centres[v, s, 0]), float(vertex_centres[v, s, 1]),
                                  float(vertex_centres[v, s, 2]), sphere_need[s], exact_band, values, origin,
                                  resolution, band, has_exact, prim_kind, prim_centre, prim_size, prim_yaw)
            bounds[v, s] = value
            if value < sphere_need[s]:
                free[v] = False
                break
    return bounds, free


@njit(cache=True, nogil=True)
def edge_pass(edges, q_from, delta, speeds, vertex_bounds, vertex_free, joint_kind, joint_parent, joint_child,
              joint_actuated, joint_rotation, joint_translation, joint_axis, n_links, sphere_link, sphere_local,
              sphere_need, planar, exact_band, floor_m, max_points, values, origin, resolution, band, has_exact,
              prim_kind, prim_centre, prim_size, prim_yaw):
    """Status (E,) int8 and evaluated configurations (E,) int32 of every edge, by a certified cover.

    Edge e runs from q_from[e] (its first vertex) to q_from[e] + delta[e] (its second, unwrapped); speeds[e, s]
    (float32, already inflated for rounding) bounds how far sphere s's centre moves per unit t. A configuration
    at t with clearance bounds L_s >= need_s keeps sphere s free for |t' - t| <= (L_s - need_s) / speed_s (the
    clearance is 1-Lipschitz). An interval between two evaluated configurations is covered when, for every
    sphere, the two radii add up to its length. Uncovered intervals are queued first in, first out and split at
    the middle of the worst sphere's uncovered gap: the new configuration is evaluated (forward kinematics, grid
    bounds, exact clearance near obstacles); a collision ends the edge (BLOCKED_HIT). An uncovered interval over
    which the worst sphere sweeps less than ``floor_m`` ends it too (BLOCKED_GRAZE), as does a full buffer of
    ``max_points`` configurations (BLOCKED_BUDGET). FREE means every configuration of the segment is certified
    free of the obstacles: nothing uncertain is ever counted free.
    """
    count, spheres, dof = edges.shape[0], sphere_link.shape[0], delta.shape[1]
    status = np.zeros(count, dtype=np.int8)
    evaluated = np.zeros(count, dtype=np.int32)
    point_t = np.empty(max_points)
    point_bounds = np.empty((max_points, spheres))
    queue_a = np.empty(max_points, dtype=np.int64)
    queue_b = np.empty(max_points, dtype=np.int64)
    queue_open = np.empty((max_points, spheres), dtype=np.bool_)  # spheres not yet certified on the interval
    rotations = np.empty((n_links, 3, 3))
    positions = np.empty((n_links, 3))
    q = np.empty(dof)
    for e in range(count):
        first, second = edges[e, 0], edges[e, 1]
        if not (vertex_free[first] and vertex_free[second]):
            status[e] = BLOCKED_ENDPOINT
            continue
        point_t[0], point_t[1] = 0.0, 1.0
        for s in range(spheres):
            point_bounds[0, s] = vertex_bounds[first, s]
            point_bounds[1, s] = vertex_bounds[second, s]
            queue_open[0, s] = True
        points = 2
        head, tail = 0, 1  # queue slots [head, tail): a ring of max_points intervals
        queue_a[0], queue_b[0] = 0, 1
        result = FREE
        while head != tail:
            slot = head % max_points
            a, b = queue_a[slot], queue_b[slot]
            head += 1
            width = point_t[b] - point_t[a]
            worst, worst_gap = -1, 0.0
            for s in range(spheres):
                if not queue_open[slot, s]:
                    continue
                gap = (speeds[e, s] * width - (point_bounds[a, s] - sphere_need[s])
                       - (point_bounds[b, s] - sphere_need[s]))
                if gap > 0.0:
                    if gap > worst_gap:
                        worst, worst_gap = s, gap
                else:
                    queue_open[slot, s] = False
            if worst < 0:
                continue
            if speeds[e, worst] * width < floor_m:
                result = BLOCKED_GRAZE
                break
            if points == max_points or tail - head >= max_points - 1:
                result = BLOCKED_BUDGET
                break
            speed = float(speeds[e, worst])
            cover_a = (point_bounds[a, worst] - sphere_need[worst]) / speed
            cover_b = (point_bounds[b, worst] - sphere_need[worst]) / speed
            t = point_t[a] + 0.5 * (cover_a + width - cover_b)
            for d in range(dof):
                q[d] = q_from[e, d] + delta[e, d] * t
            last_link = np.int64(0)  # an int64 from the start: one specialisation of link_frames
            for s in range(spheres):
                if queue_open[slot, s] and sphere_link[s] > last_link:
                    last_link = sphere_link[s]
            link_frames(q, joint_kind, joint_parent, joint_child, joint_actuated, joint_rotation, joint_translation,
                        joint_axis, rotations, positions, last_link)
            hit = False
            for s in range(spheres):
                if not queue_open[slot, s]:
                    continue
                link = sphere_link[s]
                lx, ly, lz = sphere_local[s, 0], sphere_local[s, 1], sphere_local[s, 2]
                r = rotations[link]
                cx = positions[link, 0] + r[0, 0] * lx + r[0, 1] * ly + r[0, 2] * lz
                cy = positions[link, 1] + r[1, 0] * lx + r[1, 1] * ly + r[1, 2] * lz
                cz = 0.0 if planar else positions[link, 2] + r[2, 0] * lx + r[2, 1] * ly + r[2, 2] * lz
                value = settle_sphere(cx, cy, cz, sphere_need[s], exact_band, values, origin, resolution, band,
                                      has_exact, prim_kind, prim_centre, prim_size, prim_yaw)
                if value < sphere_need[s]:
                    hit = True
                    result = BLOCKED_HIT if value > -np.inf else BLOCKED_UNCERTAIN
                    break
                point_bounds[points, s] = value
            if hit:
                break
            point_t[points] = t
            left, right = tail % max_points, (tail + 1) % max_points
            queue_a[left], queue_b[left] = a, points
            queue_a[right], queue_b[right] = points, b
            for s in range(spheres):
                queue_open[left, s] = queue_open[slot, s]
                queue_open[right, s] = queue_open[slot, s]
            tail += 2
            points += 1
        status[e] = result
        evaluated[e] = points - 2
    return status, evaluated


@njit(cache=True, nogil=True)
def self_table_motion_pass(q_from, delta, min_step, joint_kind, joint_parent, joint_child, joint_actuated,
                           joint_rotation, joint_translation, joint_axis, n_links, sphere_link, sphere_local,
                           sphere_radii, first_of_capsule, last_of_capsule, capsule_radii, table_shapes, table_top,
                           pairs, pair_reach, lever_spheres, lever_table, lever_pairs, values, origin, resolution,
                           band, cloud, point_radius, contact_eps):
    """Colliding flags (E,) and evaluated configurations (E,) of the segments q_from[e] -> q_from[e] + delta[e] for
    the fast checker of an obstacle-free workspace (``service.roadmap.roadmap.obstacle_free_checker``: a point
    cloud out of reach, a 3-D grid), by the service's adaptive motion check, decision for decision.

    Twin of ``service.collision.motion._check_motions_reference`` with
    ``FastCollisionChecker._check_chunk_reference`` (and of ``service.collision.check_kernels``): from t = 0,
    evaluate the configuration (table gaps of the table shapes, self gaps of the pairs: bounding-sphere bound when
    far, exact axis distance when near; then grid bounds of every sphere, exact clearance where the
    bound is below the radius); a table or self gap below ``contact_eps`` or a sphere's clearance below its radius
    (``sphere_radii`` include the epsilon) is a collision; else step by max(certified free step, min_step[e])
    (gap / rate per component, rates |delta| @ levers), clipped at t = 1, which is evaluated last."""
    count, dof = q_from.shape[0], q_from.shape[1]
    spheres, capsules = sphere_link.shape[0], first_of_capsule.shape[0]
    colliding = np.zeros(count, dtype=np.bool_)
    evaluated = np.zeros(count, dtype=np.int64)
    rotations = np.empty((n_links, 3, 3))
    positions = np.empty((n_links, 3))
    centres = np.empty((spheres, 3))
    a = np.empty((capsules, 3))
    b = np.empty((capsules, 3))
    q = np.empty(dof)
    rate_spheres = np.empty(spheres)
    rate_table = np.empty(table_shapes.shape[0])
    rate_pairs = np.empty(pairs.shape[0])
    inverse = 1.0 / resolution
    for e in range(count):
        for rates, levers in ((rate_spheres, lever_spheres), (rate_table, lever_table), (rate_pairs, lever_pairs)):
            for k in range(rates.shape[0]):
                value = 0.0
                for d in range(dof):
                    value += abs(delta[e, d]) * levers[d, k]
                rates[k] = value
        t = 0.0
        while True:
            for d in range(dof):
                q[d] = q_from[e, d] + delta[e, d] * t
            link_frames(q, joint_kind, joint_parent, joint_child, joint_actuated, joint_rotation, joint_translation,
                        joint_axis, rotations, positions)
            sphere_centres(rotations, positions, sphere_link, sphere_local, False, centres)
            evaluated[e] += 1
            for c in range(capsules):
                for x in range(3):
                    a[c, x] = centres[first_of_capsule[c], x]
                    b[c, x] = centres[last_of_capsule[c], x]
            hit = False
            step = np.inf
            for k in range(table_shapes.shape[0]):
                shape = table_shapes[k]
                gap = min(a[shape, 2], b[shape, 2]) - capsule_radii[shape] - table_top
                hit |= gap < contact_eps
                step = _step_bound(gap, rate_table[k], step)
            for k in range(pairs.shape[0]):
                gap = capsule_pair_gap(a, b, pairs[k, 0], pairs[k, 1], pair_reach[k], capsule_radii, contact_eps)
                hit |= gap < contact_eps
                step = _step_bound(gap, rate_pairs[k], step)
            if not hit:
                for s in range(spheres):
                    x, y, z = centres[s, 0], centres[s, 1], centres[s, 2]
                    # DistanceGrid.bounds: the nearest voxel (np.rint, clipped) and the distance to its centre
                    si, sj, sk = (x - origin[0]) * inverse, (y - origin[1]) * inverse, (z - origin[2]) * inverse
                    ci = min(max(np.rint(si), 0.0), float(values.shape[0] - 1))
                    cj = min(max(np.rint(sj), 0.0), float(values.shape[1] - 1))
                    ck = min(max(np.rint(sk), 0.0), float(values.shape[2] - 1))
                    offset = math.sqrt((si - ci) ** 2 + (sj - cj) ** 2 + (sk - ck) ** 2) * resolution
                    value = values[int(ci), int(cj), int(ck)]
                    lower = -np.inf if value <= -band else value - offset
                    upper = np.inf if value >= band else value + offset
                    if upper < sphere_radii[s]:
                        hit = True
                        break
                    if lower < sphere_radii[s]:
                        nearest = np.inf
                        for p in range(cloud.shape[0]):
                            dx, dy, dz = x - cloud[p, 0], y - cloud[p, 1], z - cloud[p, 2]
                            nearest = min(nearest, math.sqrt(dx * dx + dy * dy + dz * dz))
                        lower = nearest - point_radius
                        if lower < sphere_radii[s]:
                            hit = True
                            break
                    step = _step_bound(lower - sphere_radii[s], rate_spheres[s], step)
            if hit:
                colliding[e] = True
                break
            if t >= 1.0:
                break
            t = min(t + max(step, min_step[e]), 1.0)
    return colliding, evaluated
