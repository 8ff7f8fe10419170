"""Cost-to-go labels on a uniform C-space grid: Dijkstra from sampled goals (c2g-HOF's 2-DoF and 3-DoF labels).

The grid has R cells per joint. A continuous joint (limits [-π, π]) wraps around: its cells sit at
lower + i * (upper - lower) / R for i = 0 .. R-1, and cell R-1 neighbours cell 0 across the ±π seam. A
bounded joint's cells are ``np.linspace(lower, upper, R)``, without wrap. Every cell is joined to all of
its 3^d - 1 neighbours (8-connected in 2-D, 26-connected in 3-D); an edge costs the joint-space Euclidean
length of its (wrapped) step and exists iff both cells and ``edge_checks`` evenly spaced interior points
of the straight step (fractions k / (edge_checks + 1), k = 1 .. edge_checks) are collision-free.

Edge-check resolution: consecutive checked configurations along an edge are step / (edge_checks + 1)
apart in joint space, i.e. spacing_j / (edge_checks + 1) per moving joint j, where spacing_j is the cell
spacing (2π/R on a continuous joint, (upper - lower)/(R - 1) on a bounded one). With the robot's lever
arms the largest unchecked link-point motion is sum_j lever_j * spacing_j / (edge_checks + 1) (m); for
planar2 at R = 128, edge_checks = 1 that is 0.025 m along joint 1 and 0.038 m on a diagonal, coarser than
the planners' default motion resolution (0.01 m), so a label path is only as safe as the grid.

All checked configurations (cells and edge interiors, axis-aligned and diagonal) lie on a refined lattice
with edge_checks + 1 times the resolution along every axis. The cells are checked first; then only the
interior lattice points of edges whose two cells are both free, in batches through
``checker.check_validated``; the node and edge masks follow by array indexing, and the undirected graph
goes to ``scipy.sparse.csgraph.dijkstra`` as a CSR matrix.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from service.robots import RobotModel
from training.dataset.goals import GoalPreference, draw_goal_indices
from training.dataset.labels import WorkspaceLabels

__all__ = ["GridLabelOptions", "grid_axes", "grid_spacing_rad", "label_grid"]

_CHECK_BATCH = 65536  # configurations per check_validated call


def _positive_int(owner: str, name: str, value, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{owner}.{name} must be an integer >= {minimum}; got {value!r}")


@dataclass(frozen=True)
class GridLabelOptions:
    """How grid labels are made.

    cells_per_joint: R, grid cells along every joint (the paper uses 360 for 2-DoF, 64 for 3-DoF); >= 3,
        so that the two ways round a continuous joint are distinct edges.
    goals: M, distinct free goal cells drawn per workspace (the paper draws 500).
    edge_checks: interior collision checks per edge, evenly spaced (1 = the midpoint; 0 = cells only).
    """

    cells_per_joint: int = 128
    goals: int = 64
    edge_checks: int = 1

    def __post_init__(self) -> None:
        _positive_int("GridLabelOptions", "cells_per_joint", self.cells_per_joint, 3)
        _positive_int("GridLabelOptions", "goals", self.goals, 1)
        _positive_int("GridLabelOptions", "edge_checks", self.edge_checks, 0)


def grid_axes(robot: RobotModel, cells_per_joint: int) -> tuple[np.ndarray, ...]:
    """Per joint, the R cell values (rad): wrapped (R values, upper excluded) on continuous joints,
    ``np.linspace(lower, upper, R)`` on bounded ones."""
    _positive_int("grid_axes", "cells_per_joint", cells_per_joint, 3)
    axes = []
    for (lower, upper), wraps in zip(robot.joint_limits_rad, robot.continuous_joints, strict=True):
        if wraps:
            axes.append(lower + np.arange(cells_per_joint) * ((upper - lower) / cells_per_joint))
        else:
            axes.append(np.linspace(lower, upper, cells_per_joint))
    return tuple(axes)


def grid_spacing_rad(robot: RobotModel, cells_per_joint: int) -> np.ndarray:
    """Cell spacing (dof,) in rad: (upper - lower) / R on continuous joints, / (R - 1) on bounded ones."""
    span = robot.joint_limits_rad[:, 1] - robot.joint_limits_rad[:, 0]
    return span / np.where(robot.continuous_joints, cells_per_joint, cells_per_joint - 1)


def _half_directions(dof: int) -> list[tuple[int, ...]]:
    """The (3^d - 1) / 2 neighbour steps whose first non-zero entry is +1 (each undirected edge once)."""
    return [d for d in itertools.product((-1, 0, 1), repeat=dof) if next((x for x in d if x), 0) == 1]


class _Lattice:
    """The refined lattice: ``scale`` = edge_checks + 1 points per cell spacing along every axis."""

    def __init__(self, robot: RobotModel, cells: int, scale: int) -> None:
        self.cells = cells
        self.scale = scale
        self.wraps = tuple(bool(w) for w in robot.continuous_joints)
        self.shape = tuple(cells * scale if w else (cells - 1) * scale + 1 for w in self.wraps)
        self.lower = robot.joint_limits_rad[:, 0].copy()
        self.step = grid_spacing_rad(robot, cells) / scale

    def configurations(self, flat: np.ndarray) -> np.ndarray:
        """Lattice points (n, dof) in rad for flat lattice indices (n,); all within the joint limits."""
        index = np.stack(np.unravel_index(flat, self.shape), axis=1)
        return self.lower + index * self.step

    def edge_ranges(self, direction: tuple[int, ...]) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per axis, the source cells of the edges along ``direction`` and their target cells."""
        sources, targets = [], []
        for delta, wraps in zip(direction, self.wraps, strict=True):
            if wraps or delta == 0:
                source = np.arange(self.cells)
            else:
                source = np.arange(1, self.cells) if delta < 0 else np.arange(self.cells - 1)
            sources.append(source)
            targets.append((source + delta) % self.cells)
        return sources, targets

    def interior(self, sources: list[np.ndarray], direction: tuple[int, ...], k: int) -> tuple[np.ndarray, ...]:
        """Open-mesh lattice indices of the k-th interior point (1 <= k < scale) of every edge."""
        index = [(source * self.scale + k * delta) % size
                 for source, delta, size in zip(sources, direction, self.shape, strict=True)]
        return np.ix_(*index)


def _check_flat(checker, lattice: _Lattice, flat: np.ndarray) -> np.ndarray:
    colliding = np.empty(flat.size, dtype=bool)
    for start in range(0, flat.size, _CHECK_BATCH):
        part = flat[start:start + _CHECK_BATCH]
        colliding[start:start + _CHECK_BATCH] = checker.check_validated(lattice.configurations(part))
    return colliding


@dataclass(frozen=True)
class GridGraph:
    """The C-space grid of one workspace: configurations (R^d, dof) rad in C order of grid_shape, free (R^d,)
    flags, and the undirected graph (R^d, R^d) CSR of collision-free edges weighted by their length (rad)."""

    configurations: np.ndarray
    grid_shape: tuple[int, ...]
    free: np.ndarray
    graph: csr_matrix
    checks: int
    collision_s: float
    graph_s: float

    def neighbours(self, cell: int) -> tuple[np.ndarray, np.ndarray]:
        """Adjacent cells and edge lengths (rad) of ``cell`` (edges stored once; both directions returned)."""
        row = slice(self.graph.indptr[cell], self.graph.indptr[cell + 1])
        column = slice(self._transposed.indptr[cell], self._transposed.indptr[cell + 1])
        return (np.concatenate([self.graph.indices[row], self._transposed.indices[column]]),
                np.concatenate([self.graph.data[row], self._transposed.data[column]]))

    @property
    def _transposed(self) -> csr_matrix:
        cached = self.__dict__.get("_transposed_cache")
        if cached is None:
            cached = self.graph.transpose().tocsr()
            object.__setattr__(self, "_transposed_cache", cached)
        return cached


def build_grid_graph(robot: RobotModel, checker, cells: int, edge_checks: int) -> GridGraph:
    """The grid graph (see the module docstring for the grid and edge model) with a batched ``checker``."""
    dof = robot.dof
    grid_shape = (cells,) * dof
    lattice = _Lattice(robot, cells, edge_checks + 1)
    directions = _half_directions(dof)

    started = time.perf_counter()
    configurations = np.stack(np.meshgrid(*grid_axes(robot, cells), indexing="ij"), axis=-1).reshape(-1, dof)
    free_flat = np.empty(len(configurations), dtype=bool)
    for start in range(0, len(configurations), _CHECK_BATCH):
        free_flat[start:start + _CHECK_BATCH] = ~checker.check_validated(configurations[start:start + _CHECK_BATCH])
    free = free_flat.reshape(grid_shape)
    checks = len(configurations)

    # Edges between free cells, per direction; then the interior lattice points any of them needs.
    candidates = []
    for direction in directions:
        sources, targets = lattice.edge_ranges(direction)
        candidates.append((direction, sources, targets, free[np.ix_(*sources)] & free[np.ix_(*targets)]))
    colliding = np.zeros(lattice.shape, dtype=bool)
    if lattice.scale > 1:
        needed = np.zeros(lattice.shape, dtype=bool)
        for direction, sources, _, both_free in candidates:
            for k in range(1, lattice.scale):
                needed[lattice.interior(sources, direction, k)] |= both_free
        flat = np.flatnonzero(needed)
        colliding.flat[flat] = _check_flat(checker, lattice, flat)
        checks += flat.size
    collision_s = time.perf_counter() - started

    started = time.perf_counter()
    cell_ids = np.arange(free_flat.size).reshape(grid_shape)
    spacing = grid_spacing_rad(robot, cells)
    rows, cols, weights = [], [], []
    for direction, sources, targets, both_free in candidates:
        ok = both_free
        for k in range(1, lattice.scale):
            ok = ok & ~colliding[lattice.interior(sources, direction, k)]
        row = cell_ids[np.ix_(*sources)][ok]
        rows.append(row)
        cols.append(cell_ids[np.ix_(*targets)][ok])
        weights.append(np.full(row.size, np.linalg.norm(np.asarray(direction) * spacing)))
    rows_all, cols_all = np.concatenate(rows), np.concatenate(cols)
    graph = csr_matrix((np.concatenate(weights), (rows_all, cols_all)), shape=(free_flat.size,) * 2)
    return GridGraph(configurations, grid_shape, free_flat, graph, int(checks), collision_s,
                     time.perf_counter() - started)


def label_grid(robot: RobotModel, checker, options: GridLabelOptions, rng: np.random.Generator,
               prefer: GoalPreference | None = None, preferred_share: float = 0.0) -> WorkspaceLabels:
    """Grid cost-to-go labels for one workspace (see the module docstring for the grid and edge model).

    ``checker`` is a batched collision checker for ``robot`` in the workspace (a FastCollisionChecker);
    ``rng`` alone draws the ``options.goals`` distinct free goal cells, ``preferred_share`` of them among the
    cells ``prefer`` flags when given (``training.dataset.goals``). Returns WorkspaceLabels with
    configurations (R^d, dof) in C order of grid_shape (R,)*d, costs (M, R^d) float32 (inf where a cell is
    in collision or cannot reach the goal), and stats {"edges", "collision_checks", "free_cells",
    "seconds": {"collision", "graph", "dijkstra"}}. Raises ValueError when fewer cells are free than goals.
    """
    if not isinstance(options, GridLabelOptions):
        raise TypeError(f"options must be GridLabelOptions; got {type(options).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    grid = build_grid_graph(robot, checker, options.cells_per_joint, options.edge_checks)
    free_ids = np.flatnonzero(grid.free)
    if free_ids.size < options.goals:
        raise ValueError(f"{robot.name} grid of {grid.grid_shape} has {free_ids.size} free cells, fewer than the "
                         f"{options.goals} goals requested; expected goals <= free cells")
    preferred = None if prefer is None or preferred_share == 0.0 else prefer(grid.configurations[free_ids])
    goal_indices, region_goals = draw_goal_indices(free_ids, options.goals, rng, preferred, preferred_share)
    started = time.perf_counter()
    costs = dijkstra(grid.graph, directed=False, indices=goal_indices).astype(np.float32)
    dijkstra_s = time.perf_counter() - started
    configurations, grid_shape, free_flat, checks = grid.configurations, grid.grid_shape, grid.free, grid.checks
    rows_all = grid.graph.data
    collision_s, graph_s = grid.collision_s, grid.graph_s

    return WorkspaceLabels(
        configurations=configurations, grid_shape=grid_shape, free=free_flat, goal_indices=goal_indices,
        costs=costs,
        stats={"edges": int(rows_all.size), "collision_checks": int(checks), "free_cells": int(free_ids.size),
               "preferred_goals": region_goals,
               "seconds": {"collision": collision_s, "graph": graph_s, "dijkstra": dijkstra_s}},
    )
