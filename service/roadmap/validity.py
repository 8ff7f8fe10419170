"""A roadmap invalidated for one workspace: certified vertex and edge checks against its obstacles (compiled).

The roadmap (``service.roadmap.roadmap``) is free of self-collision and the table; per workspace only the
obstacles are checked. A clearance grid (exact clearances at voxel centres, 1-Lipschitz bounds as
``service.collision.DistanceGrid``) bounds every link sphere; spheres close to an obstacle get the exact clearance.
Vertices are checked at their stored sphere centres; an edge is free only when a cover of certified intervals spans
the whole segment (``kernels.edge_pass``), so an edge called free here is free for the fast motion check at any
resolution, and for FCL. Extra vertices (a workspace's goal regions, a query's start and goal) are appended and
connected to their nearest free vertices by edges checked the same way (``extend_validity``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

from service.collision import CollisionOptions
from service.collision.distance_grid import DistanceGrid
from service.collision.geometry_kernels import primitive_arrays
from service.collision.obstacles import ObstacleSet
from service.roadmap import kernels
from service.roadmap.neighbours import periodic_shift, periodic_tree
from service.roadmap.roadmap import (
    KernelRobot,
    Roadmap,
    edge_motion,
    kernel_robot,
    obstacle_free_checker,
    self_table_free,
    self_table_motion_free,
    sphere_levers,
    vertex_sphere_centres,
)
from service.robots import RobotModel
from service.workspace import Workspace

CONTACT_EPS_M = 1e-9  # as the fast checker: a sphere touching an obstacle collides


@dataclass(frozen=True)
class DRMOptions:
    """Per-workspace settings of the dynamic-roadmap labeller.

    goals: goal vertices (Dijkstra sources) per workspace.
    grid_resolution_m: voxel size of the clearance grid (exact, unclamped, built per workspace).
    exact_band_m: a sphere whose grid bound is within this of its need gets its exact clearance (None: the grid
        resolution). Without primitives (a point cloud) there are no exact clearances: bounds below the need
        count blocked.
    floor_m: an edge whose cover would need intervals over which a sphere sweeps less than this is blocked.
    max_points: configurations evaluated per edge at most (then blocked).
    margin_m: added to every sphere's radius, for float rounding (float32 centres, kernel arithmetic).
    point_cloud_band_m: clamp of the grid built for point-cloud workspaces (``DistanceGrid``).
    """

    goals: int = 50
    grid_resolution_m: float = 0.04
    exact_band_m: float | None = None
    floor_m: float = 0.001
    max_points: int = 256
    margin_m: float = 1e-6
    point_cloud_band_m: float = 0.3

    def __post_init__(self) -> None:
        if isinstance(self.goals, bool) or not isinstance(self.goals, int | np.integer) or self.goals < 1:
            raise ValueError(f"DRMOptions.goals must be an integer >= 1; got {self.goals!r}")
        for name in ("grid_resolution_m", "floor_m", "margin_m", "point_cloud_band_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"DRMOptions.{name} must be > 0; got {getattr(self, name)!r}")
        if self.max_points < 3:
            raise ValueError(f"DRMOptions.max_points must be >= 3; got {self.max_points!r}")

    @property
    def exact_band(self) -> float:
        return self.grid_resolution_m if self.exact_band_m is None else float(self.exact_band_m)


@dataclass(frozen=True, eq=False)
class KernelObstacles:
    """A workspace as the kernels see it: clearance grid (values, origin, resolution, band) and primitives."""

    values: np.ndarray
    origin: np.ndarray
    resolution: float
    band: float
    has_exact: bool
    primitives: tuple  # prim_kind, prim_centre, prim_size, prim_yaw
    source: tuple  # the workspace's primitives (for the numpy reference)

    @property
    def grid(self) -> tuple:
        return self.values, self.origin, self.resolution, self.band


def _grid_box(robot: RobotModel, radii: np.ndarray, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """Grid extent (lower, upper) (3,): the arm's reach, from just below the table top when there is one."""
    reach = float(robot.joint_lever_arms_m.max() + np.linalg.norm(robot.parsed.joints[0].origin[:3, 3]))
    lower, upper = np.full(3, -reach), np.full(3, reach)
    if robot.table is not None:
        lower[2] = robot.table.top_z_m - float(radii.max()) - 2 * resolution
    if robot.workspace_dim == 2:
        lower[2] = upper[2] = 0.0
    return lower, upper


def workspace_obstacles(robot: RobotModel, workspace: Workspace, options: DRMOptions) -> KernelObstacles:
    """The clearance grid of ``workspace``: exact and unclamped (compiled) for primitives, else a DistanceGrid."""
    shape_robot = kernel_robot(robot)
    lower, upper = _grid_box(robot, shape_robot.radii, options.grid_resolution_m)
    resolution = options.grid_resolution_m
    if workspace.primitives:
        prims = primitive_arrays(workspace.primitives)
        shape = np.ceil((upper - lower) / resolution).astype(np.int64) + 1
        values = kernels.grid_values(shape, lower, resolution, np.inf, *prims)
        return KernelObstacles(values=values, origin=lower, resolution=resolution, band=np.inf, has_exact=True,
                               primitives=prims, source=tuple(workspace.primitives))
    dim = robot.workspace_dim
    grid = DistanceGrid(ObstacleSet(workspace, CollisionOptions().point_radius_m), lower[:dim], upper[:dim],
                        resolution, options.point_cloud_band_m)
    values = grid.values.reshape(*grid.values.shape, *([1] if dim == 2 else []))
    origin = np.concatenate([grid.origin_m, [0.0]]) if dim == 2 else grid.origin_m
    return KernelObstacles(values=np.ascontiguousarray(values), origin=origin, resolution=grid.resolution_m,
                           band=grid.band_m, has_exact=False, primitives=primitive_arrays(()), source=())


GRAPH_KEY = ("graph",)


@dataclass(frozen=True, eq=False)
class RoadmapValidity:
    """A roadmap invalidated for one workspace (optionally with extra vertices appended after its own).

    vertices (N, dof): the roadmap's then the extra ones; vertex_free (N,); vertex_bounds (N, S) float32 clearance
    lower bounds (m) of each link sphere at each vertex; edges (E', 2) int32: the roadmap's then the new ones to
    extra vertices; costs (E',) rad; edge_status (E',) int8 (``kernels`` statuses, 0 free); edge_evaluated
    (E',) configurations evaluated per edge; obstacles: the workspace as the kernels see it (for extending);
    stats: counts and seconds per stage.
    """

    vertices: np.ndarray
    vertex_free: np.ndarray
    vertex_bounds: np.ndarray
    edges: np.ndarray
    costs: np.ndarray
    edge_status: np.ndarray
    edge_evaluated: np.ndarray
    obstacles: KernelObstacles
    stats: dict = field(default_factory=dict)
    _trees: dict = field(default_factory=dict, repr=False)
    """What is built on first use: the free vertices' trees by robot name (a string), the free graph under GRAPH_KEY
    (a tuple, so that no robot's name can be taken for it)."""

    @property
    def edge_free(self) -> np.ndarray:
        return self.edge_status == kernels.FREE

    def free_vertex_tree(self, robot: RobotModel) -> tuple[cKDTree, np.ndarray]:
        """A ``periodic_tree`` of the free vertices and their indices (F,), built on first use (every query of the
        workspace joins its roots and goal to them)."""
        if robot.name not in self._trees:
            indices = np.flatnonzero(self.vertex_free)
            self._trees[robot.name] = periodic_tree(robot, self.vertices[indices])[0], indices
        return self._trees[robot.name]

    def graph(self) -> csr_matrix:
        """The free roadmap as an undirected (N, N) csr matrix holding each free edge once (built on first use;
        a query's search adds its new edges to it)."""
        if GRAPH_KEY not in self._trees:
            free, count = self.edge_free, len(self.vertices)
            edges = self.edges[free]
            self._trees[GRAPH_KEY] = csr_matrix((self.costs[free], (edges[:, 0], edges[:, 1])), shape=(count, count))
        return self._trees[GRAPH_KEY]


def _need(shape_robot: KernelRobot, options: DRMOptions) -> np.ndarray:
    return shape_robot.radii + CONTACT_EPS_M + options.margin_m


def obstacle_vertex_pass(centres: np.ndarray, robot: RobotModel, obstacles: KernelObstacles,
                         options: DRMOptions) -> tuple[np.ndarray, np.ndarray]:
    """Clearance bounds (n, S) and obstacle-free flags (n,) of configurations given by sphere centres (n, S, 3)."""
    return kernels.vertex_pass(np.ascontiguousarray(centres, dtype=np.float32), _need(kernel_robot(robot), options),
                               options.exact_band, *obstacles.grid, obstacles.has_exact, *obstacles.primitives)


def _connect_extra(robot: RobotModel, vertices: np.ndarray, free: np.ndarray, extra: np.ndarray, neighbours: int,
                   query: bool, free_tree: tuple[cKDTree, np.ndarray] | None = None) -> np.ndarray:
    """Pairs (m, 2) joining each extra vertex (numbered from N = len(vertices)) to its ``neighbours`` nearest free
    vertices (wrapped distance; ``free``: flags of the N vertices and the extra ones), deduplicated. Without
    ``query`` those are old or extra vertices (a workspace's goal regions); with ``query`` (a query's roots, then
    its goal last) they are the N vertices only (``free_tree``: their ``RoadmapValidity.free_vertex_tree``, built
    here when not given), and every root is joined to the goal directly: an edge between two roots adds nothing to
    a search that starts from all of them, and would take a root's place among another's nearest."""
    count = len(vertices)
    numbers = count + np.arange(len(extra))
    pairs = [np.empty((0, 2), dtype=np.int64)]
    if query:
        if free_tree is None:
            candidates = np.flatnonzero(free[:count])
            free_tree = periodic_tree(robot, vertices[candidates])[0], candidates
        tree, candidates = free_tree
        k, queried = min(neighbours, len(candidates)), periodic_shift(robot, extra)
    else:
        candidates = np.concatenate([np.flatnonzero(free[:count]), numbers])
        k = min(neighbours, len(candidates) - 1) + 1  # each extra vertex finds itself first
        tree, shifted = periodic_tree(robot, np.concatenate([vertices, extra])[candidates])
        queried = shifted[-len(extra):]
    if k >= (1 if query else 2):
        _, found = tree.query(queried, k=k)
        pairs.append(np.column_stack([np.repeat(numbers, k), candidates[np.reshape(found, -1)]]))
    if query and len(extra) > 1:
        pairs.append(np.column_stack([numbers[:-1], np.full(len(extra) - 1, numbers[-1])]))
    pairs = np.concatenate(pairs)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    pairs = np.column_stack([pairs.min(axis=1), pairs.max(axis=1)])
    return np.unique(pairs, axis=0).astype(np.int32)


def _obstacle_edge_pass(robot: RobotModel, vertices: np.ndarray, edges: np.ndarray, delta: np.ndarray,
                        speeds: np.ndarray, bounds: np.ndarray, free: np.ndarray, obstacles: KernelObstacles,
                        options: DRMOptions) -> tuple[np.ndarray, np.ndarray]:
    """Statuses (E,) and configurations evaluated (E,) of ``edges`` against the obstacles (compiled)."""
    shape_robot = kernel_robot(robot)
    return kernels.edge_pass(
        edges, np.ascontiguousarray(vertices[edges[:, 0]]), np.ascontiguousarray(delta), speeds, bounds, free,
        *shape_robot.chain, shape_robot.n_links, shape_robot.sphere_link, shape_robot.sphere_local,
        _need(shape_robot, options), shape_robot.planar, options.exact_band, options.floor_m, options.max_points,
        *obstacles.grid, obstacles.has_exact, *obstacles.primitives)


def _with_stats(validity: RoadmapValidity, seconds: dict) -> RoadmapValidity:
    status = validity.edge_status
    validity.stats.update({
        "vertices": len(validity.vertices), "free_vertices": int(validity.vertex_free.sum()),
        "edges": len(validity.edges), "free_edges": int((status == kernels.FREE).sum()),
        "evaluated": int(validity.edge_evaluated.sum()),
        "edge_status": {name: int((status == k).sum()) for k, name in enumerate(kernels.STATUS_NAMES)},
        "seconds": seconds})
    return validity


class InconsistentEdgeStatusError(ValueError):
    """Known edge statuses that do not fit the roadmap or this workspace's vertex pass."""


def known_edge_pass(roadmap: Roadmap, free: np.ndarray, status: np.ndarray,
                    evaluated: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge statuses (E,) int8 and evaluation counts (E,) int32 computed earlier for this workspace (another
    replica's edge pass, ``service.app.roadmap_record``), checked against the roadmap and this workspace's vertex
    flags ``free`` (V,): one valid status per edge, an edge with a colliding end never free, every end-vertex status
    where an end collides. InconsistentEdgeStatusError otherwise."""
    status = np.asarray(status)
    evaluated = np.asarray(evaluated)
    edges = roadmap.edges
    if status.shape != (len(edges),) or evaluated.shape != (len(edges),) or status.dtype != np.int8:
        raise InconsistentEdgeStatusError(f"expected {len(edges)} int8 statuses and counts, got {status.dtype} "
                                          f"{status.shape} and {evaluated.shape}")
    if status.min(initial=0) < 0 or status.max(initial=0) >= len(kernels.STATUS_NAMES) or evaluated.min(initial=0) < 0:
        raise InconsistentEdgeStatusError("statuses or counts outside their ranges")
    blocked_end = ~(free[edges[:, 0]] & free[edges[:, 1]])
    if np.any((status == kernels.BLOCKED_ENDPOINT) != blocked_end):
        raise InconsistentEdgeStatusError("the statuses do not match this workspace's colliding vertices")
    return status.astype(np.int8, copy=True), evaluated.astype(np.int32, copy=True)


def invalidate_roadmap(robot: RobotModel, roadmap: Roadmap, workspace: Workspace, options: DRMOptions | None = None,
                       extra_vertices: np.ndarray | None = None, obstacles: KernelObstacles | None = None,
                       known_edges: tuple[np.ndarray, np.ndarray] | None = None) -> RoadmapValidity:
    """Which vertices and edges of ``roadmap`` are free in ``workspace`` (the reusable core of a ``drm`` planner).

    ``extra_vertices`` (n, dof): appended as ``extend_validity`` does. ``known_edges``: (statuses, counts) of an
    earlier edge pass for this workspace, roadmap and options, used instead of the edge pass (the grid and the
    vertex pass still run, and check them: ``known_edge_pass``).
    """
    options = options or DRMOptions()
    if roadmap.urdf_sha256 != robot.urdf_sha256:
        raise ValueError(f"roadmap was built for another URDF of {roadmap.robot_name!r}; expected {robot.name!r}")
    seconds = {}
    start = time.perf_counter()
    obstacles = obstacles or workspace_obstacles(robot, workspace, options)
    seconds["grid"] = time.perf_counter() - start
    start = time.perf_counter()
    bounds, free = obstacle_vertex_pass(roadmap.vertex_centres, robot, obstacles, options)
    seconds["vertices"] = time.perf_counter() - start
    start = time.perf_counter()
    if known_edges is not None:
        status, evaluated = known_edge_pass(roadmap, free, *known_edges)
    else:
        status, evaluated = _obstacle_edge_pass(robot, roadmap.vertices, roadmap.edges, roadmap.delta,
                                                roadmap.speeds, bounds, free, obstacles, options)
    seconds["edges"] = time.perf_counter() - start
    validity = _with_stats(RoadmapValidity(
        vertices=roadmap.vertices, vertex_free=free, vertex_bounds=bounds, edges=roadmap.edges, costs=roadmap.costs,
        edge_status=status, edge_evaluated=evaluated, obstacles=obstacles), seconds)
    if extra_vertices is not None and len(extra_vertices):
        validity = extend_validity(robot, roadmap, validity, extra_vertices, options)
    return validity


def extend_validity(robot: RobotModel, roadmap: Roadmap, validity: RoadmapValidity, extra_vertices: np.ndarray,
                    options: DRMOptions | None = None, query: bool = False, self_table: bool = True) -> RoadmapValidity:
    """``validity`` with ``extra_vertices`` (n, dof) appended (indices N, N + 1, ...; within the limits and free
    of self-collision and the table, which is not checked here) and joined to their k nearest free vertices (k
    of the roadmap's spec); with ``query`` they are a query's roots and, last, its goal (see ``_connect_extra``).
    Only the new edges are checked: against the obstacles as every edge is, then those free of the obstacles
    against self and table as the roadmap's were (``self_table_edges_free``), the dearer check; an edge that fails
    it is dropped, one the obstacles block keeps that status (its self/table check is not run). Without
    ``self_table`` that second check is left to the caller: the new edges free of the obstacles count free (a lazy
    search checks only those its path takes). ``validity`` is left as it was.
    """
    options = options or DRMOptions()
    seconds = dict(validity.stats.get("seconds", {}))
    start = time.perf_counter()
    checker = obstacle_free_checker(robot)
    extra = np.asarray(extra_vertices, dtype=float).reshape(-1, robot.dof)
    extra_bounds, extra_free = obstacle_vertex_pass(vertex_sphere_centres(checker, extra), robot,
                                                    validity.obstacles, options)
    bounds = np.concatenate([validity.vertex_bounds, extra_bounds])
    free = np.concatenate([validity.vertex_free, extra_free])
    vertices = np.concatenate([validity.vertices, extra])
    pairs = _connect_extra(robot, validity.vertices, free, extra, roadmap.spec.neighbours, query,
                           validity.free_vertex_tree(robot) if query else None)
    delta, speeds = edge_motion(robot, vertices, pairs, sphere_levers(checker))
    status, evaluated = _obstacle_edge_pass(robot, vertices, pairs, delta, speeds, bounds, free, validity.obstacles,
                                            options)
    if self_table:
        checked = np.flatnonzero(status == kernels.FREE)
        q_from = vertices[pairs[checked, 0]]
        kept = np.ones(len(pairs), dtype=bool)
        kept[checked[~self_table_edges_free(robot, roadmap, q_from, q_from + delta[checked])]] = False
        pairs, delta, status, evaluated = pairs[kept], delta[kept], status[kept], evaluated[kept]
    seconds["extra_vertices"] = seconds.get("extra_vertices", 0.0) + time.perf_counter() - start
    return _with_stats(RoadmapValidity(
        vertices=vertices, vertex_free=free, vertex_bounds=bounds, edges=np.concatenate([validity.edges, pairs]),
        costs=np.concatenate([validity.costs, np.linalg.norm(delta, axis=1)]),
        edge_status=np.concatenate([validity.edge_status, status]),
        edge_evaluated=np.concatenate([validity.edge_evaluated, evaluated]), obstacles=validity.obstacles,
        stats=dict(validity.stats)), seconds)


def self_table_edges_free(robot: RobotModel, roadmap: Roadmap, q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
    """Flags (B,): the segments q_from -> q_to (B, dof; unwrapped) are free of self-collision and the table, checked
    as ``roadmap``'s edges were (today's motion check, compiled, when its spec says "motion")."""
    checker = obstacle_free_checker(robot)
    if roadmap.spec.self_table_check == "motion":
        return self_table_motion_free(checker, q_from, q_to)
    return self_table_free(checker, q_from, q_to, roadmap.spec)
