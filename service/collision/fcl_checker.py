"""Exact collision checking with FCL (python-fcl): link shapes vs obstacles, self and table.

Link meshes are checked as their solid convex hulls (``fcl.Convex``): a hull contains its mesh, catches an
obstacle wholly inside a link (a triangle-soup ``BVHModel`` does not: 261 vs 471 hits of 3,000 spheres around
the Panda's link3) and is faster against boxes (23 vs 39 µs per check, same mesh). A flat mesh, which has no
hull, is checked as its triangles. The table or floor is the half-space below its top (nothing passes under it).

Self and table pairs pass a numpy broad phase first: a pair whose bounding capsules (exact for capsules,
containing for cylinders and boxes) are apart, or a link whose capsule's box misses the table's, cannot collide
and is not handed to FCL; FCL decides every other pair, as its own AABB broad phase does for the obstacles.
"""

from __future__ import annotations

import threading

import fcl
import numpy as np

from service.collision.fcl_pose_kernels import shape_poses
from service.collision.geometry_kernels import chain_arrays
from service.collision.obstacles import ObstacleSet
from service.collision.options import CollisionOptions
from service.collision.workspace_fit import check_workspace_fits
from service.robots import LinkShape, RobotModel
from service.robots.segments import segment_distances
from service.robots.world import capsules_in_world
from service.workspace import Workspace

_BROAD_PHASE_SLACK_M = 1e-6  # pairs whose bounding capsules come this close go to FCL


def _link_geometry(shape: LinkShape):
    if shape.kind == "mesh":
        return _mesh_geometry(shape.hull_vertices_m, shape.hull_faces, solid=len(shape.hull_faces) > 0
                              and _is_solid(shape.hull_vertices_m))
    if shape.kind == "capsule":
        return fcl.Capsule(shape.radius_m, shape.length_m)
    if shape.kind == "cylinder":
        return fcl.Cylinder(shape.radius_m, shape.length_m)
    if shape.kind == "sphere":
        return fcl.Sphere(shape.radius_m)
    return fcl.Box(*shape.size_m)


def _is_solid(vertices: np.ndarray) -> bool:
    """Whether points (V, 3) span three dimensions (have a hull with volume)."""
    centred = vertices - vertices.mean(axis=0)
    return len(vertices) >= 4 and np.linalg.svd(centred, compute_uv=False)[-1] > 1e-9


def _mesh_geometry(vertices: np.ndarray, faces: np.ndarray, solid: bool):
    """A hull (V, 3), (F, 3) as an FCL Convex; a flat mesh as a triangle BVH."""
    if solid:
        return fcl.Convex(np.ascontiguousarray(vertices, dtype=float), len(faces),
                          np.column_stack([np.full(len(faces), 3), faces]).ravel().astype(np.int32))
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(faces))
    model.addSubModel(np.ascontiguousarray(vertices, dtype=float), np.ascontiguousarray(faces, dtype=np.int32))
    model.endModel()
    return model


def _obstacle_objects(obstacles: ObstacleSet) -> list[fcl.CollisionObject]:
    if not obstacles.uses_primitives:
        sphere = fcl.Sphere(obstacles.point_radius_m)
        points = obstacles.points_m if obstacles.dim == 3 else np.column_stack(
            [obstacles.points_m, np.zeros(len(obstacles.points_m))])
        return [fcl.CollisionObject(sphere, fcl.Transform(point)) for point in points]
    return [primitive.fcl_object() for primitive in obstacles.primitives]


class FCLCollisionChecker:
    """Exact checker for one robot in one workspace (one configuration at a time, in C++ via FCL).

    ``checks`` counts the configurations checked so far.
    """

    batched = False

    def __init__(self, robot: RobotModel, workspace: Workspace, options: CollisionOptions | None = None) -> None:
        self.robot = robot
        self.options = options or CollisionOptions()
        check_workspace_fits(robot, workspace)
        self.obstacles = ObstacleSet(workspace, self.options.point_radius_m)
        self._shapes = robot.shapes
        self._links = [fcl.CollisionObject(_link_geometry(shape), fcl.Transform()) for shape in self._shapes]
        self._local_rotations = np.array([shape.origin[:3, :3] for shape in self._shapes])
        self._local_positions = np.array([shape.origin[:3, 3] for shape in self._shapes])
        self._shape_link = np.array([shape.link_index for shape in self._shapes], dtype=np.intp)
        self._robot_manager = fcl.DynamicAABBTreeCollisionManager()
        self._robot_manager.registerObjects(self._links)
        self._robot_manager.setup()
        self._obstacles_built: fcl.DynamicAABBTreeCollisionManager | None = None  # on the first check
        self._obstacles_lock = threading.Lock()
        by_link: dict[int, list[int]] = {}
        for k, shape in enumerate(self._shapes):
            by_link.setdefault(shape.link_index, []).append(k)
        pair_shapes = [(i, j) for a, b in robot.self_collision_pairs for i in by_link[a] for j in by_link[b]]
        self._self_pair_shapes = np.array(pair_shapes, dtype=np.intp).reshape(-1, 2)
        self._self_pairs = [(self._links[i], self._links[j]) for i, j in pair_shapes]
        self._table_shapes = np.array([k for link in robot.table_link_indices for k in by_link[link]], dtype=np.intp)
        self._table_links = [self._links[k] for k in self._table_shapes]
        capsules = [shape.bounding_capsule() for shape in self._shapes]
        self._capsule_a = np.array([c[0] for c in capsules]).reshape(-1, 3)  # (K, 3) link frame
        self._capsule_b = np.array([c[1] for c in capsules]).reshape(-1, 3)
        self._capsule_r = np.array([c[2] for c in capsules], dtype=float)
        self._table = None
        if robot.table is not None:
            self._table_top_z = robot.table.top_z_m
            self._table = fcl.CollisionObject(fcl.Halfspace(np.array([0.0, 0.0, 1.0]), self._table_top_z),
                                              fcl.Transform())
        self._request = fcl.CollisionRequest()
        self._pose_inputs = (*chain_arrays(robot.chain), int(robot.chain.n_links), self._shape_link.astype(np.int64),
                             np.ascontiguousarray(self._local_rotations, dtype=float).reshape(-1, 3, 3),
                             np.ascontiguousarray(self._local_positions, dtype=float).reshape(-1, 3),
                             np.ascontiguousarray(self._capsule_a), np.ascontiguousarray(self._capsule_b),
                             self._capsule_r, self._self_pair_shapes.astype(np.int64),
                             self._table_shapes.astype(np.int64), self._table is not None,
                             float(self._table_top_z) if self._table is not None else 0.0, _BROAD_PHASE_SLACK_M)
        self.checks = 0

    def check(self, q) -> np.ndarray:
        """Colliding flags (B,) for configurations q (B, dof); q is validated and clamped first."""
        return self.check_validated(self.robot.validate_configurations(q))

    def check_validated(self, q: np.ndarray) -> np.ndarray:
        """Like ``check`` for q (B, dof) already validated."""
        poses = self._poses(q)
        colliding = np.empty(q.shape[0], dtype=bool)
        for row in range(q.shape[0]):
            colliding[row] = self._colliding_at(*(part[row] for part in poses))
        self.checks += q.shape[0]
        return colliding

    def any_colliding_validated(self, q: np.ndarray) -> bool:
        """Whether any of q (B, dof) collides, checked in row order, stopping at the first collision."""
        return self.first_colliding_validated(q) is not None

    def first_colliding_validated(self, q: np.ndarray) -> int | None:
        """Index of the first row of q (B, dof) that collides, checked in row order; None when all are free."""
        poses = self._poses(q)
        for row in range(q.shape[0]):
            self.checks += 1
            if self._colliding_at(*(part[row] for part in poses)):
                return row
        return None

    def _poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For q (B, dof): world rotations (B, K, 3, 3) and positions (B, K, 3) of the K collision shapes, and
        the broad phase's verdicts: self pairs (B, P) and table shapes (B, T) that FCL must check (compiled:
        ``fcl_pose_kernels.shape_poses``)."""
        return shape_poses(np.ascontiguousarray(q, dtype=float), *self._pose_inputs)

    def _poses_reference(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``_poses`` in numpy over the batch: the compiled kernel's readable reference."""
        rotations, positions = self.robot.chain.link_frames(q)
        link_rotations, link_positions = rotations[:, self._shape_link], positions[:, self._shape_link]
        shape_p = np.einsum("bsij,sj->bsi", link_rotations, self._local_positions) + link_positions
        capsule_a, capsule_b = capsules_in_world(link_rotations, link_positions, self._capsule_a, self._capsule_b)
        i, j = self._self_pair_shapes[:, 0], self._self_pair_shapes[:, 1]
        pair_gaps = segment_distances(capsule_a[:, i], capsule_b[:, i], capsule_a[:, j], capsule_b[:, j])
        self_near = pair_gaps - self._capsule_r[i] - self._capsule_r[j] <= _BROAD_PHASE_SLACK_M
        table_near = np.zeros((q.shape[0], len(self._table_shapes)), dtype=bool)
        if self._table is not None and len(self._table_shapes):
            a, b = capsule_a[:, self._table_shapes, 2], capsule_b[:, self._table_shapes, 2]
            lowest = np.minimum(a, b) - self._capsule_r[self._table_shapes]
            table_near = lowest <= self._table_top_z + _BROAD_PHASE_SLACK_M
        return link_rotations @ self._local_rotations, shape_p, self_near, table_near

    def _obstacle_manager(self) -> fcl.DynamicAABBTreeCollisionManager:
        """The obstacles' FCL broad phase, built on the first check that reaches the obstacles (once, under a lock):
        a cloud's 2,048 sphere objects take 10–15 ms to build, and a plan whose every edge the fast checker
        certifies never needs them, so a workspace is created (or fetched from the shared store) without them."""
        if self._obstacles_built is None:
            with self._obstacles_lock:
                if self._obstacles_built is None:
                    manager = fcl.DynamicAABBTreeCollisionManager()
                    manager.registerObjects(_obstacle_objects(self.obstacles))
                    manager.setup()
                    self._obstacles_built = manager
        return self._obstacles_built

    @property
    def obstacles_built(self) -> bool:
        """Whether the obstacles' FCL objects exist yet (a check has reached them)."""
        return self._obstacles_built is not None

    def _colliding_at(self, shape_rotations: np.ndarray, shape_positions: np.ndarray, self_near: np.ndarray,
                      table_near: np.ndarray) -> bool:
        """Whether the shapes at these poses ((K, 3, 3), (K, 3)) collide: the table and self pairs the broad phase
        left (``_poses``), then the obstacles. A shape is placed only when a check needs it (placing all K costs
        about 2 µs each, more than the table check that most colliding configurations end in)."""
        placed = [False] * len(self._links)

        def place(shape: int) -> None:
            if not placed[shape]:
                placed[shape] = True
                obj = self._links[shape]
                obj.setRotation(shape_rotations[shape])
                obj.setTranslation(shape_positions[shape])

        result = fcl.CollisionResult()  # stays empty until a pair collides, so one serves every pair
        for k in np.flatnonzero(table_near):
            place(self._table_shapes[k])
            if fcl.collide(self._table_links[k], self._table, self._request, result):
                return True
        for k in np.flatnonzero(self_near):
            place(self._self_pair_shapes[k, 0])
            place(self._self_pair_shapes[k, 1])
            first, second = self._self_pairs[k]
            if fcl.collide(first, second, self._request, result):
                return True
        for shape in range(len(self._links)):
            place(shape)
        self._robot_manager.update()
        data = fcl.CollisionData(request=self._request)
        self._obstacle_manager().collide(self._robot_manager, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)
