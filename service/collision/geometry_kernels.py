"""Compiled (numba, nopython, cached, nogil) geometry shared by the collision kernels: forward kinematics of one
configuration, link-sphere centres, exact clearance to primitives, capsule-axis distances, free-step bounds.

Array layouts (C-contiguous float64 unless noted): chain ``joint_kind`` (J,) int64 (0 fixed, 1 revolute/continuous,
2 prismatic), ``joint_parent``/``joint_child`` (J,) int64 link indices, ``joint_actuated`` (J,) int64 (-1 fixed),
``joint_rotation`` (J, 3, 3), ``joint_translation`` (J, 3), ``joint_axis`` (J, 3); primitives (each one's
``kernel_row``, ``service.workspace.primitives``) ``prim_kind`` (P,) int64 (its ``kernel_kind``: 0 box, 1 sphere,
2 cylinder, 3 circle), ``prim_centre`` (P, 3), ``prim_size`` (P, 3) (box: edge lengths; sphere/circle: radius, -, -;
cylinder: radius, height, -), ``prim_yaw`` (P, 2) (cos, sin) of a box's yaw. Readable
references: ``KinematicChain.link_frames``, ``LinkPointTransformer``, ``signed_distance_to_primitives``,
``segment_distances`` (the property tests of ``tests/service/roadmap/test_kernels.py`` hold them equal).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def chain_arrays(chain) -> tuple:
    """(joint_kind, joint_parent, joint_child, joint_actuated, joint_rotation, joint_translation, joint_axis) of a
    ``KinematicChain``: ``link_frames``' chain arrays (layouts above)."""
    joints = chain.joints
    return (np.array([{"fixed": 0, "revolute": 1, "continuous": 1, "prismatic": 2}[j.joint_type] for j in joints],
                     dtype=np.int64),
            np.array([j.parent_link_index for j in joints], dtype=np.int64),
            np.array([j.child_link_index for j in joints], dtype=np.int64),
            np.array([-1 if j.actuated_index is None else j.actuated_index for j in joints], dtype=np.int64),
            np.ascontiguousarray([j.origin[:3, :3] for j in joints], dtype=float).reshape(-1, 3, 3),
            np.ascontiguousarray([j.origin[:3, 3] for j in joints], dtype=float).reshape(-1, 3),
            np.ascontiguousarray([j.axis for j in joints], dtype=float).reshape(-1, 3))


def primitive_arrays(primitives) -> tuple:
    """(kind, centre, size, yaw) arrays of ``primitive_clearance``: each primitive's ``kernel_row`` and centre."""
    count = len(primitives)
    kind = np.zeros(count, dtype=np.int64)
    centre, size, yaw = np.zeros((count, 3)), np.zeros((count, 3)), np.zeros((count, 2))
    yaw[:, 0] = 1.0
    for k, prim in enumerate(primitives):
        kind[k], size[k], yaw[k] = prim.kernel_row()
        centre[k] = prim.pose()[1]
    return kind, centre, size, yaw


@njit(cache=True, nogil=True)
def link_frames(q, joint_kind, joint_parent, joint_child, joint_actuated, joint_rotation, joint_translation,
                joint_axis, rotations, positions, last_link=-1):
    """Forward kinematics of one configuration q (dof,) into rotations (L, 3, 3) and positions (L, 3).

    ``last_link`` >= 0: stop at the first joint whose child link comes after it (the chain is root first)."""
    for a in range(3):
        positions[0, a] = 0.0
        for b in range(3):
            rotations[0, a, b] = 1.0 if a == b else 0.0
    for k in range(joint_kind.shape[0]):
        parent, child = joint_parent[k], joint_child[k]
        if last_link >= 0 and child > last_link:
            break
        tx, ty, tz = joint_translation[k, 0], joint_translation[k, 1], joint_translation[k, 2]
        o = joint_rotation[k]
        kind = joint_kind[k]
        x, y, z = joint_axis[k, 0], joint_axis[k, 1], joint_axis[k, 2]
        cos, sin = 1.0, 0.0
        if kind == 1:
            angle = q[joint_actuated[k]]
            cos, sin = math.cos(angle), math.sin(angle)
        about_z = kind == 1 and x == 0.0 and y == 0.0
        if about_z and z < 0.0:
            sin = -sin
        for a in range(3):
            p0, p1, p2 = rotations[parent, a, 0], rotations[parent, a, 1], rotations[parent, a, 2]
            positions[child, a] = positions[parent, a] + p0 * tx + p1 * ty + p2 * tz
            m0 = p0 * o[0, 0] + p1 * o[1, 0] + p2 * o[2, 0]
            m1 = p0 * o[0, 1] + p1 * o[1, 1] + p2 * o[2, 1]
            m2 = p0 * o[0, 2] + p1 * o[1, 2] + p2 * o[2, 2]
            if about_z:  # @ Rot(z, angle): a mix of the first two columns
                rotations[child, a, 0] = cos * m0 + sin * m1
                rotations[child, a, 1] = cos * m1 - sin * m0
                rotations[child, a, 2] = m2
            elif kind == 1:  # @ Rot(axis, angle), Rodrigues
                one = 1.0 - cos
                rotations[child, a, 0] = (m0 * (cos + one * x * x) + m1 * (one * x * y + sin * z)
                                          + m2 * (one * x * z - sin * y))
                rotations[child, a, 1] = (m0 * (one * x * y - sin * z) + m1 * (cos + one * y * y)
                                          + m2 * (one * y * z + sin * x))
                rotations[child, a, 2] = (m0 * (one * x * z + sin * y) + m1 * (one * y * z - sin * x)
                                          + m2 * (cos + one * z * z))
            else:
                rotations[child, a, 0], rotations[child, a, 1], rotations[child, a, 2] = m0, m1, m2
        if kind == 2:
            travel = q[joint_actuated[k]]
            for a in range(3):
                shift = rotations[child, a, 0] * x + rotations[child, a, 1] * y + rotations[child, a, 2] * z
                positions[child, a] += shift * travel


@njit(cache=True, nogil=True)
def sphere_centres(rotations, positions, sphere_link, sphere_local, planar, out):
    """World centres (S, 3) of the link spheres; ``planar``: z set to 0 (a top-view workspace)."""
    for s in range(sphere_link.shape[0]):
        link = sphere_link[s]
        for a in range(3):
            value = positions[link, a]
            for b in range(3):
                value += rotations[link, a, b] * sphere_local[s, b]
            out[s, a] = value
        if planar:
            out[s, 2] = 0.0


@njit(cache=True, nogil=True, inline="always")
def primitive_clearance(x, y, z, prim_kind, prim_centre, prim_size, prim_yaw):
    """Exact signed distance (m) from the point (x, y, z) to the nearest primitive (+inf without primitives)."""
    best = np.inf
    for p in range(prim_kind.shape[0]):
        dx, dy, dz = x - prim_centre[p, 0], y - prim_centre[p, 1], z - prim_centre[p, 2]
        kind = prim_kind[p]
        if kind == 0:
            c, s = prim_yaw[p, 0], prim_yaw[p, 1]
            qx = abs(c * dx + s * dy) - 0.5 * prim_size[p, 0]
            qy = abs(-s * dx + c * dy) - 0.5 * prim_size[p, 1]
            qz = abs(dz) - 0.5 * prim_size[p, 2]
            ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
            value = math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)
        elif kind == 1:
            value = math.sqrt(dx * dx + dy * dy + dz * dz) - prim_size[p, 0]
        elif kind == 2:
            q0 = math.hypot(dx, dy) - prim_size[p, 0]
            q1 = abs(dz) - 0.5 * prim_size[p, 1]
            o0, o1 = max(q0, 0.0), max(q1, 0.0)
            value = math.sqrt(o0 * o0 + o1 * o1) + min(max(q0, q1), 0.0)
        else:
            value = math.sqrt(dx * dx + dy * dy) - prim_size[p, 0]
        if value < best:
            best = value
    return best


@njit(cache=True, nogil=True, inline="always")
def _segment_distance(a, b, i, j):
    """Distance between capsule axes i and j (rows of a, b (C, 3)): ``service.robots.segments`` formula by formula
    (Ericson's clamped parametric method, segments under 1e-10 m are points)."""
    eps = 1e-20
    d1x, d1y, d1z = b[i, 0] - a[i, 0], b[i, 1] - a[i, 1], b[i, 2] - a[i, 2]
    d2x, d2y, d2z = b[j, 0] - a[j, 0], b[j, 1] - a[j, 1], b[j, 2] - a[j, 2]
    rx, ry, rz = a[i, 0] - a[j, 0], a[i, 1] - a[j, 1], a[i, 2] - a[j, 2]
    aa = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    bb = d1x * d2x + d1y * d2y + d1z * d2z
    safe_a = aa if aa > eps else 1.0
    safe_e = e if e > eps else 1.0
    denom = aa * e - bb * bb
    s = min(max((bb * f - c * e) / denom, 0.0), 1.0) if denom > eps * max(aa * e, eps) else 0.0
    t = (bb * s + f) / safe_e
    if t < 0:
        s = min(max(-c / safe_a, 0.0), 1.0)
    elif t > 1:
        s = min(max((bb - c) / safe_a, 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    if aa > eps:
        if e <= eps:
            t = 0.0
            s = min(max(-c / safe_a, 0.0), 1.0)
    else:
        s = 0.0
        t = min(max(f / safe_e, 0.0), 1.0) if e > eps else 0.0
    dx = a[i, 0] + d1x * s - (a[j, 0] + d2x * t)
    dy = a[i, 1] + d1y * s - (a[j, 1] + d2y * t)
    dz = a[i, 2] + d1z * s - (a[j, 2] + d2z * t)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, nogil=True, inline="always")
def capsule_pair_gap(a, b, i, j, reach, capsule_radii, contact_eps):
    """Lower bound on the gap (m) between capsules i and j (ends a, b (C, 3)): the exact segment gap when their
    bounding spheres (``reach``: the sum of their radii about the segments' midpoints) overlap, else the
    bounding-sphere gap plus ``contact_eps`` (then never below ``contact_eps``: no contact)."""
    gx = (a[i, 0] + b[i, 0]) * 0.5 - (a[j, 0] + b[j, 0]) * 0.5
    gy = (a[i, 1] + b[i, 1]) * 0.5 - (a[j, 1] + b[j, 1]) * 0.5
    gz = (a[i, 2] + b[i, 2]) * 0.5 - (a[j, 2] + b[j, 2]) * 0.5
    squared = gx * gx + gy * gy + gz * gz
    if squared < reach * reach:
        return _segment_distance(a, b, i, j) - capsule_radii[i] - capsule_radii[j]
    return math.sqrt(squared) - reach + contact_eps


@njit(cache=True, nogil=True, inline="always")
def _step_bound(gap, rate, step):
    """``service.collision.fast_checker._free_step`` for one component: min(step, max(gap, 0) / rate) if rate > 0."""
    if rate > 0.0:
        return min(step, max(gap, 0.0) / rate)
    return step
