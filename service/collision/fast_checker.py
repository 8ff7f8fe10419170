"""Fast batched collision checking over (B, dof) configurations, conservative with respect to FCL.

Obstacles: spheres covering every link shape, tested against a clearance grid with certified bounds;
spheres whose bounds straddle their radius are settled by an exact clearance query. Self-collision and
the table: bounding capsules, exact segment distances. The only false "colliding" answers come from the
sphere cover (at most ``sphere_overshoot_m`` beyond a capsule) and from bounding capsules of non-capsule
shapes; no configuration FCL calls colliding is called free.
"""

from __future__ import annotations

import threading

import numpy as np

from service.collision import check_kernels
from service.collision.distance_grid import DistanceGrid, GridSamples
from service.collision.lever_bounds import pair_gap_levers, point_levers, segment_levers
from service.collision.motion import MotionResolution
from service.collision.obstacles import ObstacleSet
from service.collision.options import CollisionOptions
from service.collision.sphere_kernels import smallest_point_segment_gaps, smallest_sphere_gaps
from service.collision.workspace_fit import check_workspace_fits
from service.robots import RobotModel
from service.robots.segments import segment_distances
from service.robots.spheres import LinkPointTransformer, robot_capsules, robot_spheres
from service.workspace import Workspace

_CHUNK = 512  # configurations per inner batch: small enough to stay in cache
_CONTACT_EPS_M = 1e-9
_GROUP_MIN_PAIRS = 16  # link pairs with this many capsule pairs (sphere-covered meshes) are checked as one block
_PARTS: dict[tuple[int, CollisionOptions], tuple[RobotModel, dict]] = {}
_PARTS_LOCK = threading.Lock()


def _free_step(gaps: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """Per row, min over components of gap / rate (B,): how far t may move before any gap can close."""
    with np.errstate(divide="ignore", invalid="ignore"):
        steps = np.where(rates > 0, np.maximum(gaps, 0.0) / rates, np.inf)
    return steps.min(axis=1) if steps.shape[1] else np.full(steps.shape[0], np.inf)


class FastCollisionChecker:
    """Batched checker for one robot in one workspace; build once per workspace, then query often.

    ``checks`` counts the configurations checked so far. ``compiled``: evaluate configurations and adaptive
    motions in the numba kernels of ``check_kernels`` where they apply (``self.compiled`` says whether they do);
    False runs the numpy reference (same answers). ``grid_samples``: this workspace's clearance grid sampled
    earlier (``grid.samples()``), used instead of sampling it again when it fits (see DistanceGrid).
    """

    batched = True

    def __init__(self, robot: RobotModel, workspace: Workspace, options: CollisionOptions | None = None,
                 compiled: bool = True, grid_samples: GridSamples | None = None) -> None:
        self.robot = robot
        self.options = options or CollisionOptions()
        check_workspace_fits(robot, workspace)
        self.obstacles = ObstacleSet(workspace, self.options.point_radius_m)
        self.dim = robot.workspace_dim
        self._table_top_z = None if robot.table is None else robot.table.top_z_m
        parts = self._robot_parts()
        self.__dict__.update(parts)
        self.grid = self._build_grid(grid_samples)
        self.checks = 0
        self._kernel_inputs = check_kernels.kernel_inputs(self, _CONTACT_EPS_M) if compiled else None
        self.compiled = self._kernel_inputs is not None
        self._lever_arms = np.ascontiguousarray(robot.joint_lever_arms_m, dtype=float)

    def _large_pair_groups(self) -> list[tuple[slice, np.ndarray, np.ndarray]]:
        """Link pairs with at least ``_GROUP_MIN_PAIRS`` capsule pairs (sphere-covered meshes): (slice of
        ``_self_pairs``, capsules of one link (n,), of the other (m,)), the slice holding their n * m pairs in
        row-major order, checked as dense blocks (sphere-sphere distances, and segment distances for the few
        capsules that are not points)."""
        caps = self.capsules
        self._point_capsule = np.all(caps.a_local_m == caps.b_local_m, axis=1)
        groups, start = [], 0
        pair_links = caps.link_index[self._self_pairs] if self._self_pairs.size else np.zeros((0, 2), dtype=np.intp)
        for end in range(1, len(pair_links) + 1):
            if end == len(pair_links) or tuple(pair_links[end]) != tuple(pair_links[start]):
                part = self._self_pairs[start:end]
                first, second = np.unique(part[:, 0]), np.unique(part[:, 1])
                if end - start >= _GROUP_MIN_PAIRS and len(first) * len(second) == end - start:
                    groups.append((slice(start, end), first, second))
                start = end
        self._generic_pairs = np.ones(len(self._self_pairs), dtype=bool)
        for part, *_ in groups:
            self._generic_pairs[part] = False
        return groups

    def _build_grid(self, samples: GridSamples | None = None) -> DistanceGrid:
        resolution = self.options.grid_resolution_2d_m if self.dim == 2 else self.options.grid_resolution_m
        reach = float(self.robot.joint_lever_arms_m.max() + np.linalg.norm(self.robot.parsed.joints[0].origin[:3, 3]))
        band = float(self.spheres.radii_m.max() + resolution * np.sqrt(self.dim) + resolution)
        lower = np.full(self.dim, -reach)
        upper = np.full(self.dim, reach)
        if self._table_top_z is not None:
            lower[2] = self._table_top_z - band
        return DistanceGrid(self.obstacles, lower, upper, resolution, band, samples)

    def _robot_parts(self) -> dict:
        """What the checker holds that depends on the robot and options alone (capsules, spheres, link pairs,
        their groups, lever bounds, the kernels' robot tuple), computed once per robot and options: a few ms of
        every new workspace's checker, tens of ms with the levers. Shared by checkers (concurrent ones too: nothing
        here holds per-call state) and never written."""
        key = (id(self.robot), self.options)
        with _PARTS_LOCK:
            cached = _PARTS.get(key)
        if cached is not None and cached[0] is self.robot:
            return cached[1]
        robot = self.robot
        self.capsules = robot_capsules(robot)
        self.spheres = robot_spheres(self.capsules, self.options.sphere_overshoot_m)
        self._sphere_points = LinkPointTransformer(self.spheres.link_index, self.spheres.centres_local_m)
        shape_of_link = {}
        for k, link in enumerate(self.capsules.link_index):
            shape_of_link.setdefault(int(link), []).append(k)
        self._self_pairs = np.array([(i, j) for a, b in robot.self_collision_pairs
                                     for i in shape_of_link[a] for j in shape_of_link[b]],
                                    dtype=np.intp).reshape(-1, 2)
        self._table_shapes = np.array([k for link in robot.table_link_indices for k in shape_of_link[link]],
                                      dtype=np.intp)
        self._large_groups = self._large_pair_groups()
        self._levers = self._component_levers()
        half = np.linalg.norm(self.capsules.b_local_m - self.capsules.a_local_m, axis=1) * 0.5
        i, j = self._self_pairs[:, 0], self._self_pairs[:, 1]
        self._pair_reach = half[i] + half[j] + self.capsules.radii_m[i] + self.capsules.radii_m[j] + _CONTACT_EPS_M
        self._kernel_robot = check_kernels.kernel_robot(self, _CONTACT_EPS_M)
        names = ("capsules", "spheres", "_sphere_points", "_self_pairs", "_table_shapes", "_large_groups",
                 "_point_capsule", "_generic_pairs", "_levers", "_pair_reach", "_kernel_robot")
        parts = {name: getattr(self, name) for name in names}  # left writable: numba would compile read-only apart
        with _PARTS_LOCK:
            _PARTS[key] = (robot, parts)
        return parts

    def _component_levers(self) -> dict[str, np.ndarray]:
        """(dof, K) bounds on how fast each checked gap can shrink per unit joint motion (m/rad).

        Obstacle spheres: the speed of their centres; table shapes: of their axis segments;
        self-collision pairs: of the gap between their axis segments (see ``lever_bounds``); a dense group of
        sphere pairs: for each joint between its two links, the fastest sphere centre of the farther link (the
        nearer link's spheres do not move against the joint's axis).
        """
        caps, spheres = self.capsules, self.spheres
        table = self._table_shapes
        generic = self._self_pairs[self._generic_pairs]
        end_levers = np.maximum(point_levers(self.robot, caps.link_index, caps.a_local_m),  # (dof, C): a point's
                                point_levers(self.robot, caps.link_index, caps.b_local_m))  # speed peaks at an end
        child = np.array([j.child_link_index for j in self.robot.parsed.actuated_joints])
        group_levers = []
        for _, first, second in self._large_groups:  # only joints between the two links move one against the other
            near, far = sorted((int(caps.link_index[first[0]]), int(caps.link_index[second[0]])))
            far_spheres = first if caps.link_index[first[0]] == far else second
            between = (child > near) & (child <= far)
            group_levers.append(np.where(between, end_levers[:, far_spheres].max(axis=1), 0.0))
        return {"spheres": point_levers(self.robot, spheres.link_index, spheres.centres_local_m),
                "table": segment_levers(self.robot, caps.link_index[table], caps.a_local_m[table],
                                        caps.b_local_m[table]),
                "pairs": np.column_stack([pair_gap_levers(self.robot, caps.link_index, caps.a_local_m,
                                                          caps.b_local_m, generic), *group_levers])}

    def check(self, q) -> np.ndarray:
        """Colliding flags (B,) for configurations q (B, dof); q is validated and clamped first."""
        return self.check_validated(self.robot.validate_configurations(q))

    def check_validated(self, q: np.ndarray) -> np.ndarray:
        """Like ``check`` for q (B, dof) already validated (the inner loop of planners)."""
        if self.compiled:
            self.checks += q.shape[0]
            q = np.ascontiguousarray(q, dtype=float)
            return check_kernels.check_configurations(q, np.zeros_like(q), *self._kernel_inputs)[0]
        colliding = np.empty(q.shape[0], dtype=bool)
        for start in range(0, q.shape[0], _CHUNK):
            colliding[start:start + _CHUNK] = self._check_chunk_reference(q[start:start + _CHUNK])
        self.checks += q.shape[0]
        return colliding

    def any_colliding_validated(self, q: np.ndarray) -> bool:
        """Whether any of q (B, dof), already validated, collides."""
        return bool(self.check_validated(q).any())

    def check_with_free_steps_validated(self, q: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Colliding flags (B,) and certified free steps (B,) for motions through q (B, dof).

        ``speed`` (B, dof) holds |dq/dt| per joint (rad per unit t). For a free row, every configuration
        q + s * dq with |s| < step[row] is collision-free (clearances shrink at most at the lever-arm
        rates); colliding rows get step 0.
        """
        self.checks += q.shape[0]
        if self.compiled:
            return check_kernels.check_configurations(np.ascontiguousarray(q, dtype=float),
                                                      np.ascontiguousarray(speed, dtype=float), *self._kernel_inputs)
        colliding = np.empty(q.shape[0], dtype=bool)
        steps = np.empty(q.shape[0])
        for start in range(0, q.shape[0], _CHUNK):
            part = slice(start, start + _CHUNK)
            colliding[part], steps[part] = self._check_chunk_reference(q[part], speed[part])
        return colliding, steps

    def adaptive_motions_validated(self, q_from: np.ndarray, q_to: np.ndarray, min_step: np.ndarray,
                                   until: int = 0) -> tuple[np.ndarray, int]:
        """Colliding flags (B,) of the segments q_from -> q_to (B, dof) by the compiled adaptive march (each step
        the larger of the certified free step and min_step (B,), in units of t), and how many segments were
        marched: all of them (``until`` 0), up to the first colliding one (1) or the first free one (2); flags of
        segments not marched are False. Needs ``self.compiled``."""
        q_from = np.ascontiguousarray(q_from, dtype=float)
        colliding, evaluated, marched = check_kernels.adaptive_motions(
            q_from, np.ascontiguousarray(q_to - q_from, dtype=float), np.ascontiguousarray(min_step, dtype=float),
            until, *self._kernel_inputs)
        self.checks += int(evaluated.sum())
        return colliding, int(marched)

    def march_path_validated(self, waypoints: np.ndarray, min_step: np.ndarray, edge: int, t: float,
                             budget: int) -> tuple[bool, int, float]:
        """The compiled adaptive march along the path's edges waypoints[e] -> waypoints[e + 1] (waypoints (E + 1,
        dof), min_step (E,) in units of t) from (edge, t), for about ``budget`` evaluations: (flagged, edge, t), the
        first configuration it flags, or (False, edge, t) where to go on (edge E: the rest is certified free).
        Needs ``self.compiled``."""
        flagged, edge, t, evaluated = check_kernels.march_path(np.ascontiguousarray(waypoints, dtype=float),
                                                               np.ascontiguousarray(min_step, dtype=float),
                                                               int(edge), float(t), int(budget), *self._kernel_inputs)
        self.checks += int(evaluated)
        return bool(flagged), int(edge), float(t)

    def march_motion_validated(self, q_from: np.ndarray, q_to: np.ndarray, t: float,
                               resolution: MotionResolution) -> tuple[bool, float, float]:
        """``march_path_validated`` for the one motion q_from -> q_to (both (dof,), float64, already validated)
        from ``t`` to its end, in one compiled call (``check_kernels.march_motion``): (flagged, t, the resolution's
        step in units of t). Needs ``self.compiled``."""
        motion = (self._lever_arms, float(resolution.max_link_displacement_m),
                  float(resolution.max_joint_step_rad or 0.0))
        flagged, t, step, evaluated = check_kernels.march_motion(q_from, q_to, float(t), motion,
                                                                 *self._kernel_inputs)
        self.checks += int(evaluated)
        return bool(flagged), float(t), float(step)

    def _check_chunk_reference(self, q: np.ndarray, speed: np.ndarray | None = None):
        """Colliding flags (B,); with ``speed`` (B, dof), also certified free steps (B,): the numpy reference of
        ``check_kernels.check_configurations``."""
        rotations, positions = self.robot.chain.link_frames(q)
        step = None if speed is None else np.full(q.shape[0], np.inf)
        centres = self._sphere_points(rotations, positions)
        hit = np.zeros(q.shape[0], dtype=bool)
        if self._table_shapes.size or self._self_pairs.size:
            radii = self.capsules.radii_m
            a = centres[:, self.spheres.first_of_capsule]
            b = centres[:, self.spheres.last_of_capsule]
            if self._table_shapes.size:
                lowest = np.minimum(a[:, self._table_shapes, 2], b[:, self._table_shapes, 2])
                gaps = lowest - radii[self._table_shapes] - self._table_top_z
                hit |= (gaps < _CONTACT_EPS_M).any(axis=1)
                if step is not None:
                    step = np.minimum(step, _free_step(gaps, speed @ self._levers["table"]))
            if self._self_pairs.size:
                self_hit, gaps = self._self_colliding(a, b, radii)
                hit |= self_hit
                if step is not None:
                    step = np.minimum(step, _free_step(gaps, speed @ self._levers["pairs"]))
        live = np.flatnonzero(~hit)  # obstacles only matter where the table and self checks passed
        if live.size:
            spheres = centres[live, :, :self.dim]
            radii = self.spheres.radii_m + _CONTACT_EPS_M
            lower, upper = self.grid.bounds(spheres)
            blocked = (upper < radii).any(axis=1)
            rows, cols = np.nonzero((lower < radii) & ~blocked[:, None])
            if rows.size:
                exact = self.obstacles.clearance(spheres[rows, cols])
                blocked[rows[exact < radii[cols]]] = True
                lower[rows, cols] = exact
            hit[live[blocked]] = True
            if step is not None:
                step[live] = np.minimum(step[live], _free_step(lower - radii, speed[live] @ self._levers["spheres"]))
        if step is None:
            return hit
        step[hit] = 0.0
        return hit, step

    def _group_gaps(self, a: np.ndarray, b: np.ndarray, radii: np.ndarray, first: np.ndarray,
                    second: np.ndarray) -> np.ndarray:
        """Smallest exact gap (B,) between capsules ``first`` and ``second`` at end points a, b (B, C, 3): compiled
        loops for sphere-sphere and sphere-capsule pairs, segment distances for the few capsule-capsule pairs."""
        gaps = np.full(a.shape[0], np.inf)
        point = self._point_capsule
        for i in (first[point[first]], first[~point[first]]):
            for j in (second[point[second]], second[~point[second]]):
                if not (i.size and j.size):
                    continue
                if point[i[0]] and point[j[0]]:
                    gaps = np.minimum(gaps, smallest_sphere_gaps(a, radii, i, j))
                    continue
                if point[i[0]] or point[j[0]]:
                    spheres, segments = (i, j) if point[i[0]] else (j, i)
                    gaps = np.minimum(gaps, smallest_point_segment_gaps(a, b, radii, spheres, segments))
                    continue
                distances = segment_distances(a[:, i, None], b[:, i, None], a[:, None, j], b[:, None, j])
                block = distances - radii[i][:, None] - radii[j][None, :]
                gaps = np.minimum(gaps, block.reshape(a.shape[0], -1).min(axis=1))
        return gaps

    def _self_colliding(self, a: np.ndarray, b: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Any self-collision per row, and lower bounds on the checked gaps (B, P') in metres, for capsule end
        points a, b (B, C, 3) and radii (C,): one per generic pair (far ones the bounding-sphere bound, near ones
        exact), then one per sphere-covered link pair (the smallest of its exact sphere gaps)."""
        colliding = np.zeros(a.shape[0], dtype=bool)
        group_gaps = []
        for _, first, second in self._large_groups:
            gaps = self._group_gaps(a, b, radii, first, second)
            colliding |= gaps < _CONTACT_EPS_M
            group_gaps.append(gaps)
        generic = self._generic_pairs
        i, j = self._self_pairs[generic, 0], self._self_pairs[generic, 1]
        mid = (a + b) * 0.5
        reach = self._pair_reach[generic]
        gap_vectors = (mid[:, i] - mid[:, j]).reshape(-1, 3)
        squared = np.einsum("ij,ij->i", gap_vectors, gap_vectors).reshape(a.shape[0], -1)
        near = squared < reach * reach
        generic_gaps = np.sqrt(squared) - reach + _CONTACT_EPS_M
        rows, pairs = np.nonzero(near)
        if rows.size:
            pi, pj = i[pairs], j[pairs]
            gaps = segment_distances(a[rows, pi], b[rows, pi], a[rows, pj], b[rows, pj]) - radii[pi] - radii[pj]
            colliding[rows[gaps < _CONTACT_EPS_M]] = True
            generic_gaps[rows, pairs] = gaps
        return colliding, np.column_stack([generic_gaps, *group_gaps])
