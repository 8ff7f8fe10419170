"""Conservative sphere covers of convex hulls, for the fast collision checker's sphere model of mesh links.

The exact checker collides the convex hull of each link mesh (FCL), so a link's spheres must contain the whole
solid hull. A ball contains a convex piece iff it contains the piece's vertices, so the cover is built by cutting
the hull into convex pieces, worst first (each cut through the piece's centroid, across its longest principal
axis), until every piece's ball overshoots the hull by at most a target; each half of a cut piece is the hull of
its vertices on that side and of the cut plane's intersections with the piece's edges. (A ball bulging from its
piece into the rest of the hull costs nothing, so overshoot is measured against the hull, not the piece.) Every
ball's radius is the largest distance from its centre to its piece's vertices plus ``CONTAINMENT_MARGIN_M``, which
absorbs floating-point round-off.

The overshoot of a ball B(c, r) over a convex set H (the Hausdorff distance from B to H, the largest distance
from a point of B to H) is max over unit u of (c·u + r − h_H(u)), h_H the support function; it equals
r − sd_H(c) exactly, sd_H the signed distance to H's boundary (positive inside; for c inside a polytope, the least
distance to its facet planes). This module evaluates it that way, not by sampling directions.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import trimesh
from scipy.optimize import minimize
from scipy.spatial import ConvexHull, QhullError

CONTAINMENT_MARGIN_M = 1e-9
"""Added to every radius: far above the round-off of the cuts (~1e-16 m) and of Qhull, far below any tolerance."""

_CONTAINS_CHUNK = 1 << 20  # points × spheres per block in ``cover_contains``


@dataclass(frozen=True)
class SphereCover:
    """Spheres whose union contains a convex hull, in the mesh's frame.

    ``centres_m`` (S, 3) and ``radii_m`` (S,) in m; ``overshoot_m``: the Hausdorff distance from the cover to the
    hull, max over spheres of max over unit u of (c·u + r − h(u)), h the hull's support function (computed
    exactly, see ``cover_overshoot_m``).
    """

    centres_m: np.ndarray
    radii_m: np.ndarray
    overshoot_m: float


class _Hull(NamedTuple):
    vertices: np.ndarray  # (V, 3) m, a subset of the input points
    faces: np.ndarray  # (F, 3) int, outward wound; a flat hull's polygon as a fan; (0, 3) for a segment or point
    planes: np.ndarray  # (F, 4): outward unit normal n and offset b, n·x <= b inside; (0, 4) for a flat hull


def convex_hull_vertices(vertices_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of points (N, 3) m -> hull vertices (V, 3) m (a subset of the points) and outward wound
    triangle faces (F, 3) int.

    Degenerate input is handled: coplanar points give their polygon as a triangle fan (wound either way),
    collinear points their two extreme points and a single point itself, both with no faces (0, 3).
    """
    hull = _hull(vertices_m)
    return hull.vertices, hull.faces


def cover_convex_hull(hull_vertices_m: np.ndarray, target_overshoot_m: float = 0.02,
                      max_spheres: int = 64) -> SphereCover:
    """Cover the convex hull of points (V, 3) m (hull vertices, or any points) with at most ``max_spheres`` balls.

    The piece whose ball overshoots the hull most is cut in two until every ball overshoots it by at most
    ``target_overshoot_m`` or the budget is spent (then ``overshoot_m`` may exceed the target). The cover always
    contains the hull.
    """
    if max_spheres < 1:
        raise ValueError(f"max_spheres must be at least 1, got {max_spheres}")
    if not target_overshoot_m >= 0.0:
        raise ValueError(f"target_overshoot_m must be >= 0, got {target_overshoot_m}")
    hull = _hull(hull_vertices_m)
    order = itertools.count()  # breaks ties in the heap
    heap = [_heap_entry(hull, hull, order)]
    done: list[tuple] = []  # pieces that cannot be cut (a single point)
    while heap and len(heap) + len(done) < max_spheres and -heap[0][0] > target_overshoot_m:
        entry = heapq.heappop(heap)
        piece = entry[2]
        if len(piece.vertices) < 2:
            done.append(entry)
            continue
        for half in _cut(piece):
            heapq.heappush(heap, _heap_entry(half, hull, order))
    entries = heap + done
    centres = np.array([entry[3] for entry in entries])
    radii = np.array([entry[4] for entry in entries])
    return SphereCover(centres, radii, _overshoot(centres, radii, hull))


def cover_overshoot_m(centres_m: np.ndarray, radii_m: np.ndarray, hull_vertices_m: np.ndarray) -> float:
    """The Hausdorff distance (m) from the union of balls (S, 3), (S,) m to the convex hull of points (V, 3) m:
    max over spheres of (r − sd(c)), sd the signed distance of the centre to the hull (positive inside), at least 0.

    Exact (not sampled over directions), for any spheres: centres outside the hull are measured to its surface.
    """
    centres = np.asarray(centres_m, dtype=float).reshape(-1, 3)
    return _overshoot(centres, np.asarray(radii_m, dtype=float).reshape(-1), _hull(hull_vertices_m))


def cover_contains(centres_m: np.ndarray, radii_m: np.ndarray, points_m: np.ndarray) -> np.ndarray:
    """(N,) bool: whether each point (N, 3) m lies in some ball (S, 3), (S,) m (closed balls; in blocks)."""
    centres = np.asarray(centres_m, dtype=float).reshape(-1, 3)
    radii_sq = np.asarray(radii_m, dtype=float).reshape(-1) ** 2
    points = np.asarray(points_m, dtype=float).reshape(-1, 3)
    inside = np.zeros(len(points), dtype=bool)
    block = max(1, _CONTAINS_CHUNK // max(1, len(centres)))
    for start in range(0, len(points), block):
        offsets = points[start:start + block, None, :] - centres[None, :, :]
        inside[start:start + block] = (np.einsum("nsk,nsk->ns", offsets, offsets) <= radii_sq).any(axis=1)
    return inside


def _hull(points_m: np.ndarray) -> _Hull:
    """The hull of points (N, 3) m; a flat one (Qhull finds no volume) is passed to ``_flat_hull``."""
    points = np.asarray(points_m, dtype=float).reshape(-1, 3)
    if len(points) == 0 or not np.isfinite(points).all():
        raise ValueError("need at least one point, all finite")
    try:
        qhull = ConvexHull(points)
    except (QhullError, ValueError):
        return _flat_hull(points)
    index = np.full(len(points), -1)
    index[qhull.vertices] = np.arange(len(qhull.vertices))
    vertices, faces = points[qhull.vertices], index[qhull.simplices]
    normals = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    inward = np.einsum("fk,fk->f", normals, qhull.equations[:, :3]) < 0.0
    faces[inward] = faces[inward][:, ::-1]
    planes = np.column_stack([qhull.equations[:, :3], -qhull.equations[:, 3]])
    return _Hull(vertices, faces, planes)


def _flat_hull(points: np.ndarray) -> _Hull:
    """The hull of points (N, 3) m that span no volume: their polygon in the best-fit plane (a fan of triangles),
    else their extreme points along the best-fit line (one point if all coincide). The points' distance from that
    plane or line (round-off: Qhull found no volume) must be within ``CONTAINMENT_MARGIN_M``."""
    offsets = points - points.mean(axis=0)
    axes = np.linalg.svd(offsets, full_matrices=False)[2]
    try:
        polygon = ConvexHull(offsets @ axes[:2].T).vertices  # counter-clockwise in the plane
        fan = np.column_stack([np.zeros(len(polygon) - 2, dtype=int), np.arange(1, len(polygon) - 1),
                               np.arange(2, len(polygon))])
        hull, span = _Hull(points[polygon], fan, np.zeros((0, 4))), axes[:2]
    except (QhullError, ValueError):
        along = offsets @ axes[0]
        ends = np.unique([np.argmin(along), np.argmax(along)])
        hull, span = _Hull(points[ends], np.zeros((0, 3), dtype=int), np.zeros((0, 4))), axes[:1]
    residual = float(np.linalg.norm(offsets - offsets @ span.T @ span, axis=1).max())
    if residual > CONTAINMENT_MARGIN_M:
        raise ValueError(f"points {residual:.1e} m off their plane or line yet no volume: too far from the origin?")
    return hull


def _edges(hull: _Hull) -> np.ndarray:
    """(E, 2) int: vertex pairs that include every edge of the hull (faces' sides; a segment's two ends)."""
    if len(hull.faces):
        sides = np.sort(hull.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        return np.unique(sides, axis=0)
    return np.array([[0, 1]]) if len(hull.vertices) == 2 else np.zeros((0, 2), dtype=int)


def _cut(piece: _Hull) -> tuple[_Hull, _Hull]:
    """Cut a convex piece by the plane through its vertices' centroid across their longest principal axis."""
    vertices = piece.vertices
    centroid = vertices.mean(axis=0)
    axis = np.linalg.eigh(np.cov(vertices.T, bias=True))[1][:, -1]
    height = (vertices - centroid) @ axis
    ends = _edges(piece)
    ends = ends[height[ends[:, 0]] * height[ends[:, 1]] < 0.0]  # the edges that cross the plane
    t = height[ends[:, 0]] / (height[ends[:, 0]] - height[ends[:, 1]])
    crossings = vertices[ends[:, 0]] + t[:, None] * (vertices[ends[:, 1]] - vertices[ends[:, 0]])
    return (_hull(np.vstack([vertices[height <= 0.0], crossings])),
            _hull(np.vstack([vertices[height >= 0.0], crossings])))


def _ball(piece: _Hull, hull: _Hull) -> tuple[np.ndarray, float, float]:
    """A ball containing a convex piece of a hull -> centre (3,) m, radius m, overshoot over the hull m (exact).

    The centre minimises r(c) − sd(c), r(c) the distance to the piece's farthest vertex and sd the depth below the
    hull's facet planes (a convex function of c, least inside the hull), by Nelder–Mead from the centre of the
    piece's bounding box.
    """
    vertices, planes = piece.vertices, hull.planes

    def reach(centre: np.ndarray) -> float:
        return float(np.sqrt(np.einsum("vk,vk->v", vertices - centre, vertices - centre).max()))

    def overshoot(centre: np.ndarray) -> float:
        return reach(centre) + ((planes[:, :3] @ centre - planes[:, 3]).max() if len(planes) else 0.0)

    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    extent = float(np.ptp(vertices, axis=0).max())
    if extent > 0.0:
        simplex = np.vstack([centre, centre + 0.25 * extent * np.eye(3)])
        result = minimize(overshoot, centre, method="Nelder-Mead",
                          options={"initial_simplex": simplex, "xatol": 1e-4, "fatol": 1e-5})
        centre = result.x if result.fun < overshoot(centre) else centre
    radius = reach(centre) + CONTAINMENT_MARGIN_M
    return centre, radius, _overshoot(centre[None], np.array([radius]), hull)


def _heap_entry(piece: _Hull, hull: _Hull, order: itertools.count) -> tuple:
    """(−overshoot, tie-breaker, piece, centre, radius): a min-heap entry that pops the worst piece first."""
    centre, radius, overshoot = _ball(piece, hull)
    return -overshoot, next(order), piece, centre, radius


def _overshoot(centres: np.ndarray, radii: np.ndarray, hull: _Hull) -> float:
    """Max over balls (S, 3), (S,) m of r − sd_hull(c), at least 0 (see ``cover_overshoot_m``)."""
    if len(centres) == 0:
        return 0.0
    depth = np.zeros(len(centres))
    inside = np.zeros(len(centres), dtype=bool)
    if len(hull.planes):
        depth = (hull.planes[:, 3] - centres @ hull.planes[:, :3].T).min(axis=1)
        inside = depth >= 0.0
    depth[~inside] = -_distance_to_surface(centres[~inside], hull)
    return max(0.0, float((radii - depth).max()))


def _distance_to_surface(points: np.ndarray, hull: _Hull) -> np.ndarray:
    """(N,) m: the distance from points (N, 3) m to the hull's surface (a segment or point as a collapsed
    triangle), the least over its triangles of the exact point-to-triangle distance."""
    faces = hull.faces if len(hull.faces) else np.array([[0, 0, len(hull.vertices) - 1]])
    triangles = hull.vertices[faces]
    distance = np.empty(len(points))
    for i, point in enumerate(points):
        nearest = trimesh.triangles.closest_point(triangles, np.broadcast_to(point, (len(triangles), 3)))
        distance[i] = np.sqrt(((nearest - point) ** 2).sum(axis=1).min())
    return distance
