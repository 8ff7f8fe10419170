"""Compiled (numba: nopython, nogil, cached) poses of the FCL checker's link shapes and its broad phase, for the
configurations FCL is asked about (often one at a time: the flagged configurations of a march).

The readable reference is ``FCLCollisionChecker._poses_reference`` (numpy over the batch), which
``tests/service/collision/test_fcl_pose_kernels.py`` holds equal (rotations and positions to 1e-12 m, the same
broad-phase verdicts away from the slack's edge). Layouts: the chain arrays of ``geometry_kernels.link_frames``;
per shape k of K: ``shape_link`` (K,) int64, ``local_rotations`` (K, 3, 3), ``local_positions`` (K, 3),
``capsule_a``/``capsule_b`` (K, 3) bounding-capsule ends in the link frame (m), ``capsule_r`` (K,) m;
``pair_shapes`` (P, 2) int64 self pairs, ``table_shapes`` (T,) int64.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from service.collision.geometry_kernels import _segment_distance, link_frames


@njit(cache=True, nogil=True)
def shape_poses(q, joint_kind, joint_parent, joint_child, joint_actuated, joint_rotation, joint_translation,
                joint_axis, n_links, shape_link, local_rotations, local_positions, capsule_a, capsule_b, capsule_r,
                pair_shapes, table_shapes, has_table, table_top_z, slack):
    """For q (B, dof): world rotations (B, K, 3, 3) and positions (B, K, 3) m of the shapes, the self pairs (B, P)
    whose bounding capsules come within ``slack`` m, and the table shapes (B, T) whose capsule reaches within
    ``slack`` m of the table's top (all False without a table)."""
    batch, shapes = q.shape[0], shape_link.shape[0]
    rotations, positions = np.empty((n_links, 3, 3)), np.empty((n_links, 3))
    out_r, out_p = np.empty((batch, shapes, 3, 3)), np.empty((batch, shapes, 3))
    self_near = np.zeros((batch, pair_shapes.shape[0]), dtype=np.bool_)
    table_near = np.zeros((batch, table_shapes.shape[0]), dtype=np.bool_)
    world_a, world_b = np.empty((shapes, 3)), np.empty((shapes, 3))
    for row in range(batch):
        link_frames(q[row], joint_kind, joint_parent, joint_child, joint_actuated, joint_rotation, joint_translation,
                    joint_axis, rotations, positions)
        for k in range(shapes):
            link = shape_link[k]
            for a in range(3):
                r0, r1, r2 = rotations[link, a, 0], rotations[link, a, 1], rotations[link, a, 2]
                origin = positions[link, a]
                out_p[row, k, a] = origin + r0 * local_positions[k, 0] + r1 * local_positions[k, 1] \
                    + r2 * local_positions[k, 2]
                world_a[k, a] = origin + r0 * capsule_a[k, 0] + r1 * capsule_a[k, 1] + r2 * capsule_a[k, 2]
                world_b[k, a] = origin + r0 * capsule_b[k, 0] + r1 * capsule_b[k, 1] + r2 * capsule_b[k, 2]
                for b in range(3):
                    out_r[row, k, a, b] = (r0 * local_rotations[k, 0, b] + r1 * local_rotations[k, 1, b]
                                           + r2 * local_rotations[k, 2, b])
        for m in range(pair_shapes.shape[0]):
            i, j = pair_shapes[m, 0], pair_shapes[m, 1]
            gap = _segment_distance(world_a, world_b, i, j) - capsule_r[i] - capsule_r[j]
            self_near[row, m] = gap <= slack
        if has_table:
            for m in range(table_shapes.shape[0]):
                k = table_shapes[m]
                table_near[row, m] = min(world_a[k, 2], world_b[k, 2]) - capsule_r[k] <= table_top_z + slack
    return out_r, out_p, self_near, table_near
