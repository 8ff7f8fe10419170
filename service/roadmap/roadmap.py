"""A fixed roadmap per robot (the dynamic-roadmap labeller's obstacle-independent half), built once and cached.

Vertices are drawn uniformly within the joint limits and kept when free of self-collision and the table; candidate
edges join each vertex to its k nearest neighbours (wrapped joint-space distance, as ``prm_labels``) and are kept
when the whole segment is certified free of self-collision and the table (``certify_self_table_motions``). What
the per-workspace invalidation needs and does not depend on obstacles is computed here: each vertex's link-sphere
centres (float32) and, per edge, how fast each sphere centre can move (float32, from the lever-arm bounds).
"""

from __future__ import annotations

import functools
import json
import time
from dataclasses import asdict, dataclass

import numpy as np

from service.collision import FastCollisionChecker, MotionResolution, check_motions_validated, motion_step_counts
from service.collision.fast_checker import _CONTACT_EPS_M
from service.collision.lever_bounds import point_levers
from service.roadmap import kernels
from service.roadmap.neighbours import candidate_edges, sample_free_vertices, wrapped_differences
from service.robots import RobotModel
from service.workspace import Workspace

ROADMAP_FORMAT = 1
SPEED_SAFETY = 1.0 + 1e-5
"""Sphere speeds are stored as float32 and multiplied by this, so rounding never makes a bound too small."""
SELF_TABLE_CHECKS = ("motion", "certified")
FAR_POINT_M = 500.0
"""An obstacle-free workspace for the self/table checks: one cloud point this far away (outside every reach)."""


@dataclass(frozen=True)
class RoadmapSpec:
    """What determines a roadmap (with the robot's URDF): same spec, same robot -> identical roadmap.

    vertices: roadmap vertices, free of self-collision and the table.
    neighbours: k nearest neighbours tried as edges per vertex.
    seed: sampling seed; ``index`` picks one of several roadmaps of the same size (seed sequence (seed, index)).
    self_table_check: how edges are checked against self-collision and the table, once: "motion" (the fast
        motion check at the 1 cm motion resolution, as the PRM labeller; the default) or "certified" (every
        configuration of the segment certified by the lever-arm bounds, see ``certify_self_table_motions``; on the
        Gen3 it keeps about 40 % of the edges, its wrist links' gaps being too small for the bounds).
    self_table_floor: with "certified", the cover may step no less than this share of the motion-resolution
        step; an edge needing a smaller step is dropped (never counted free).
    """

    vertices: int = 5000
    neighbours: int = 12
    seed: int = 0
    index: int = 0
    self_table_check: str = "motion"
    self_table_floor: float = 0.02
    max_sampling_rounds: int = 200

    def __post_init__(self) -> None:
        for name in ("vertices", "neighbours", "max_sampling_rounds"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"RoadmapSpec.{name} must be an integer >= 1; got {value!r}")
        for name in ("seed", "index"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise ValueError(f"RoadmapSpec.{name} must be an integer >= 0; got {value!r}")
        if self.self_table_check not in SELF_TABLE_CHECKS:
            raise ValueError(f"RoadmapSpec.self_table_check must be one of {', '.join(SELF_TABLE_CHECKS)}; "
                             f"got {self.self_table_check!r}")
        if not 0.0 < self.self_table_floor <= 1.0:
            raise ValueError(f"RoadmapSpec.self_table_floor must be in (0, 1]; got {self.self_table_floor!r}")

    def to_json(self) -> str:
        return json.dumps({**asdict(self), "format": ROADMAP_FORMAT}, sort_keys=True)


@dataclass(frozen=True, eq=False)
class Roadmap:
    """A robot's fixed roadmap: vertices, edges free of self and table, and their obstacle-independent data.

    vertices: (V, dof) float64 rad within the limits. edges: (E, 2) int32 (i < j); costs (E,) float64 wrapped
    joint-space lengths (rad). vertex_centres: (V, S, 3) float32 world centres of the fast checker's link spheres.
    stats: build counts and seconds. Derived on load: ``delta`` (E, dof) float64, the unwrapped motion of each
    edge (continuous joints the short way round), and ``speeds`` (E, S) float32, bounds (m per unit t, inflated
    by SPEED_SAFETY) on the speed of each sphere centre along each edge.
    """

    robot_name: str
    urdf_sha256: str
    spec: RoadmapSpec
    vertices: np.ndarray
    edges: np.ndarray
    costs: np.ndarray
    vertex_centres: np.ndarray
    stats: dict
    delta: np.ndarray
    speeds: np.ndarray

    @property
    def nbytes(self) -> int:
        """Memory held by the arrays (bytes)."""
        return int(sum(a.nbytes for a in (self.vertices, self.edges, self.costs, self.vertex_centres, self.delta,
                                           self.speeds)))


@functools.lru_cache(maxsize=8)
def obstacle_free_checker(robot: RobotModel) -> FastCollisionChecker:
    """The fast checker in a workspace without reachable obstacles: it answers for self-collision and the table
    (built once per robot and process)."""
    far = np.full((1, robot.workspace_dim), FAR_POINT_M)
    return FastCollisionChecker(robot, Workspace.from_points(far, dim=robot.workspace_dim))


@dataclass(frozen=True, eq=False)
class KernelRobot:
    """The robot as the kernels see it: chain arrays, link spheres (the fast checker's) and radii."""

    chain: tuple
    n_links: int
    sphere_link: np.ndarray
    sphere_local: np.ndarray
    radii: np.ndarray
    planar: bool


@functools.lru_cache(maxsize=8)
def kernel_robot(robot: RobotModel) -> KernelRobot:
    joints = robot.chain.joints
    kind = np.array([{"fixed": 0, "revolute": 1, "continuous": 1, "prismatic": 2}[j.joint_type] for j in joints],
                    dtype=np.int64)
    chain = (kind, np.array([j.parent_link_index for j in joints], dtype=np.int64),
             np.array([j.child_link_index for j in joints], dtype=np.int64),
             np.array([-1 if j.actuated_index is None else j.actuated_index for j in joints], dtype=np.int64),
             np.ascontiguousarray([j.origin[:3, :3] for j in joints], dtype=float).reshape(-1, 3, 3),
             np.ascontiguousarray([j.origin[:3, 3] for j in joints], dtype=float).reshape(-1, 3),
             np.ascontiguousarray([j.axis for j in joints], dtype=float).reshape(-1, 3))
    spheres = obstacle_free_checker(robot).spheres
    return KernelRobot(chain=chain, n_links=len(robot.link_names), sphere_link=spheres.link_index.astype(np.int64),
                       sphere_local=np.ascontiguousarray(spheres.centres_local_m, dtype=float),
                       radii=spheres.radii_m.astype(float), planar=robot.workspace_dim == 2)


@functools.lru_cache(maxsize=8)
def sphere_levers(checker: FastCollisionChecker) -> np.ndarray:
    """(dof, S) bounds on the speed of the checker's link-sphere centres per unit joint motion (m/rad); computed
    once per checker (a query's edges need them too), read-only."""
    spheres = checker.spheres
    levers = point_levers(checker.robot, spheres.link_index, spheres.centres_local_m)
    levers.setflags(write=False)
    return levers


def vertex_sphere_centres(checker: FastCollisionChecker, vertices: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """World centres (V, S, 3) float32 of the checker's link spheres at each vertex."""
    out = np.empty((len(vertices), len(checker.spheres.radii_m), 3), dtype=np.float32)
    for start in range(0, len(vertices), chunk):
        rotations, positions = checker.robot.chain.link_frames(vertices[start:start + chunk])
        out[start:start + chunk] = checker._sphere_points(rotations, positions)
    return out


def edge_motion(robot: RobotModel, vertices: np.ndarray, edges: np.ndarray, levers: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Unwrapped motions (E, dof) float64 and sphere-centre speed bounds (E, S) float32 of the edges."""
    delta = wrapped_differences(robot, vertices[edges[:, 0]], vertices[edges[:, 1]])
    speeds = (np.abs(delta) @ levers * SPEED_SAFETY).astype(np.float32)
    return delta, speeds


def certify_self_table_motions(checker: FastCollisionChecker, q_from: np.ndarray, q_to: np.ndarray,
                               floor: float = 0.02, batch: int = 8192) -> np.ndarray:
    """Free flags (B,): the whole segment q_from -> q_to is certified free for ``checker`` (every configuration,
    not only sampled ones).

    Marches each segment from t = 0 by exactly the checker's certified free step (its clearance bounds hold for
    |s| < step), so consecutive configurations' certified intervals chain without a gap. A segment whose step
    falls below ``floor`` x the motion-resolution step (1 cm of link-point displacement) is called not free.
    """
    free = np.zeros(len(q_from), dtype=bool)
    for start in range(0, len(q_from), batch):
        part = slice(start, start + batch)
        free[part] = _certify_batch(checker, q_from[part], q_to[part], floor)
    return free


def _certify_batch(checker, q_from: np.ndarray, q_to: np.ndarray, floor: float) -> np.ndarray:
    delta = q_to - q_from
    speed = np.abs(delta)
    counts = motion_step_counts(checker.robot, q_from, q_to, MotionResolution())
    min_step = floor / counts
    t = np.zeros(len(q_from))
    free = np.ones(len(q_from), dtype=bool)
    active = np.arange(len(q_from))
    while active.size:
        current = q_from[active] + delta[active] * t[active, None]
        hit, step = checker.check_with_free_steps_validated(current, speed[active])
        done = t[active] >= 1.0
        blocked = hit | (~done & (step < min_step[active]))
        free[active[blocked]] = False
        t[active] = np.minimum(t[active] + step, 1.0)
        active = active[~(blocked | done)]
    return free


def self_table_free(checker: FastCollisionChecker, q_from: np.ndarray, q_to: np.ndarray,
                    spec: RoadmapSpec) -> np.ndarray:
    """Free flags (B,) of segments against self-collision and the table, by ``spec.self_table_check``."""
    if spec.self_table_check == "certified":
        return certify_self_table_motions(checker, q_from, q_to, spec.self_table_floor)
    return ~check_motions_validated(checker, q_from, q_to, MotionResolution())


def self_table_motion_free(checker: FastCollisionChecker, q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
    """Free flags (B,) of segments by today's fast motion check of ``checker`` (the obstacle-free one of
    ``obstacle_free_checker``), in the compiled twin ``kernels.self_table_motion_pass`` when it applies (a
    3-D robot, a point-cloud checker, no dense sphere-pair groups), else ``check_motions_validated`` itself (the
    twin's reference)."""

    robot, obstacles = checker.robot, checker.obstacles
    if robot.workspace_dim != 3 or obstacles.uses_primitives or not len(q_from) or checker._large_groups:
        return ~check_motions_validated(checker, q_from, q_to, MotionResolution())
    shape_robot, caps, grid = kernel_robot(robot), checker.capsules, checker.grid
    min_step = 1.0 / motion_step_counts(robot, q_from, q_to, MotionResolution())
    table_top = np.inf if checker._table_top_z is None else float(checker._table_top_z)
    levers = checker._levers
    colliding, _ = kernels.self_table_motion_pass(
        np.ascontiguousarray(q_from, dtype=float), np.ascontiguousarray(q_to - q_from, dtype=float), min_step,
        *shape_robot.chain, shape_robot.n_links, shape_robot.sphere_link, shape_robot.sphere_local,
        checker.spheres.radii_m.astype(float) + _CONTACT_EPS_M, checker.spheres.first_of_capsule.astype(np.int64),
        checker.spheres.last_of_capsule.astype(np.int64), caps.radii_m.astype(float),
        checker._table_shapes.astype(np.int64), table_top, checker._self_pairs.astype(np.int64).reshape(-1, 2),
        checker._pair_reach.astype(float), *(np.ascontiguousarray(levers[k], dtype=float)
                                              for k in ("spheres", "table", "pairs")),
        np.ascontiguousarray(grid._flat_values.reshape(grid.shape), dtype=float), grid.origin_m.astype(float),
        float(grid.resolution_m), float(grid.band_m), np.ascontiguousarray(obstacles.points_m, dtype=float),
        float(obstacles.point_radius_m), _CONTACT_EPS_M)
    return ~colliding


def build_roadmap(robot: RobotModel, spec: RoadmapSpec) -> Roadmap:
    """Sample, connect and certify the roadmap of ``spec`` for ``robot`` (deterministic; minutes at 20,000)."""
    checker = obstacle_free_checker(robot)
    rng = np.random.default_rng(np.random.SeedSequence(entropy=spec.seed, spawn_key=(spec.index,)))
    seconds = {}
    start = time.perf_counter()
    vertices, sampled = sample_free_vertices(robot, checker, spec.vertices, spec.max_sampling_rounds, rng)
    seconds["sampling"] = time.perf_counter() - start
    start = time.perf_counter()
    pairs, costs = candidate_edges(robot, vertices, spec.neighbours)
    seconds["knn"] = time.perf_counter() - start
    start = time.perf_counter()
    q_from = vertices[pairs[:, 0]]
    q_to = q_from + wrapped_differences(robot, q_from, vertices[pairs[:, 1]])
    free = self_table_free(checker, q_from, q_to, spec)
    seconds["self_table_edges"] = time.perf_counter() - start
    start = time.perf_counter()
    centres = vertex_sphere_centres(checker, vertices)
    seconds["vertex_centres"] = time.perf_counter() - start
    edges = pairs[free].astype(np.int32)
    delta, speeds = edge_motion(robot, vertices, edges, sphere_levers(checker))
    stats = {"sampled": int(sampled), "candidate_edges": len(pairs), "edges": len(edges),
             "spheres": int(centres.shape[1]), "seconds": seconds}
    return Roadmap(robot_name=robot.name, urdf_sha256=robot.urdf_sha256, spec=spec, vertices=vertices, edges=edges,
                   costs=costs[free], vertex_centres=centres, stats=stats, delta=delta, speeds=speeds)
