"""Readable numpy twin of ``service.roadmap.kernels`` (same decisions, same order; slow: tests only).

Forward kinematics is the service's (``KinematicChain.link_frames`` + ``LinkPointTransformer``), exact clearances
are ``service.workspace.signed_distance_to_primitives``: the property tests that hold kernels and reference equal
also check the kernels' own forward kinematics and distance formulas against the serving path's.
"""

from __future__ import annotations

import numpy as np

from service.roadmap.kernels import (
    BLOCKED_BUDGET,
    BLOCKED_ENDPOINT,
    BLOCKED_GRAZE,
    BLOCKED_HIT,
    BLOCKED_UNCERTAIN,
    FREE,
)
from service.robots.spheres import LinkPointTransformer
from service.workspace import signed_distance_to_primitives


def grid_bounds(centres: np.ndarray, values: np.ndarray, origin: np.ndarray, resolution: float,
                band: float) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper clearance bounds (n,) at centres (n, 3) from a (nx, ny, nz) grid (see DistanceGrid)."""
    scaled = (centres - origin) / resolution
    index = np.clip(np.floor(scaled + 0.5), 0, np.array(values.shape) - 1).astype(np.intp)
    offset = np.linalg.norm(scaled - index, axis=1) * resolution
    value = values[index[:, 0], index[:, 1], index[:, 2]]
    return value - offset, np.where(value >= band, np.inf, value + offset)


def settle_spheres(centres: np.ndarray, need: np.ndarray, exact_band: float, grid, primitives) -> np.ndarray:
    """Best lower bounds (n,) on the clearance of sphere centres (n, 3); -inf where unsettled (no primitives)."""
    values, origin, resolution, band = grid
    lower, _ = grid_bounds(centres, values, origin, resolution, band)
    out = lower.copy()
    close = lower < need + exact_band
    if primitives:
        if close.any():
            dim = primitives[0].dim
            out[close] = signed_distance_to_primitives(primitives, centres[close, :dim])
    else:
        out[close & (lower < need)] = -np.inf
    return out


def vertex_pass(vertex_centres: np.ndarray, need: np.ndarray, exact_band: float, grid,
                primitives) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (V, S) and free flags (V,); a vertex's row is -inf from its first colliding sphere on."""
    count, spheres = vertex_centres.shape[:2]
    bounds = settle_spheres(vertex_centres.reshape(-1, 3).astype(float), np.tile(need, count), exact_band, grid,
                            primitives).reshape(count, spheres)
    colliding = bounds < need
    free = ~colliding.any(axis=1)
    first = np.where(free, spheres, colliding.argmax(axis=1))
    bounds[np.arange(spheres)[None, :] > first[:, None]] = -np.inf
    return bounds, free


class SphereFK:
    """World sphere centres (S, 3) of configurations, by the serving path's forward kinematics."""

    def __init__(self, robot, sphere_link: np.ndarray, sphere_local: np.ndarray, planar: bool) -> None:
        self.robot, self.planar = robot, planar
        self.transform = LinkPointTransformer(sphere_link, sphere_local)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        rotations, positions = self.robot.chain.link_frames(q[None])
        centres = self.transform(rotations, positions)[0]
        if self.planar:
            centres = centres.copy()
            centres[:, 2] = 0.0
        return centres


def edge_pass(edges, q_from, delta, speeds, vertex_bounds, vertex_free, fk: SphereFK, need, exact_band, floor_m,
              max_points, grid, primitives) -> tuple[np.ndarray, np.ndarray]:
    """Status (E,) int8 and evaluated configurations (E,) int32; see ``kernels.edge_pass``."""
    status = np.zeros(len(edges), dtype=np.int8)
    evaluated = np.zeros(len(edges), dtype=np.int32)
    for e, (first, second) in enumerate(edges):
        if not (vertex_free[first] and vertex_free[second]):
            status[e] = BLOCKED_ENDPOINT
            continue
        speed = speeds[e].astype(float)
        point_t = [0.0, 1.0]
        point_bounds = [vertex_bounds[first], vertex_bounds[second]]
        queue = [(0, 1, np.ones(len(need), dtype=bool))]  # interval ends and its spheres not yet certified
        result = FREE
        while queue:
            a, b, open_ = queue.pop(0)
            width = point_t[b] - point_t[a]
            gaps = np.where(open_, speed * width - (point_bounds[a] - need) - (point_bounds[b] - need), 0.0)
            open_ = open_ & (gaps > 0.0)
            if not open_.any():
                continue
            worst = int(np.argmax(gaps))
            if speed[worst] * width < floor_m:
                result = BLOCKED_GRAZE
                break
            if len(point_t) == max_points:
                result = BLOCKED_BUDGET
                break
            cover_a = (point_bounds[a][worst] - need[worst]) / speed[worst]
            cover_b = (point_bounds[b][worst] - need[worst]) / speed[worst]
            t = point_t[a] + 0.5 * (cover_a + width - cover_b)
            bounds = np.full(len(need), np.nan)
            bounds[open_] = settle_spheres(fk(q_from[e] + delta[e] * t)[open_], need[open_], exact_band, grid,
                                           primitives)
            colliding = np.flatnonzero(open_ & (bounds < need))
            if colliding.size:
                result = BLOCKED_HIT if bounds[colliding[0]] > -np.inf else BLOCKED_UNCERTAIN
                break
            point_t.append(t)
            point_bounds.append(bounds)
            queue += [(a, len(point_t) - 1, open_), (len(point_t) - 1, b, open_)]
        status[e] = result
        evaluated[e] = len(point_t) - 2
    return status, evaluated
