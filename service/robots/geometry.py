"""Collision shapes attached to robot links, and their bounding capsules.

URDF has no capsule element, so a capsule is written as a cylinder plus one sphere of the same radius
at each end of its axis; the loader merges those three elements into one ``LinkShape(kind="capsule")``.
A mesh is kept as its convex hull (``kind="mesh"``): the exact checker tests the hull, the fast checker a sphere
cover of it (service.robots.sphere_cover).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

ShapeKind = Literal["capsule", "cylinder", "sphere", "box", "mesh"]


@dataclass(frozen=True, eq=False)
class LinkShape:
    """One collision primitive rigidly attached to a link.

    ``origin`` (4, 4) is the shape's pose in the link frame; capsules and cylinders have their axis
    along the origin's local z and are centred at it. ``length_m`` is the axis length of a capsule or
    cylinder (a capsule's total extent is ``length_m + 2 * radius_m``); ``size_m`` the box edges.
    """

    link_index: int
    link_name: str
    kind: ShapeKind
    origin: np.ndarray
    radius_m: float = 0.0
    length_m: float = 0.0
    size_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hull_vertices_m: np.ndarray | None = None
    hull_faces: np.ndarray | None = None
    mesh_file: str | None = None
    source_link: str | None = None

    def hull_in_link_frame(self) -> np.ndarray:
        """A mesh's hull vertices (V, 3) in the link frame (m)."""
        return self.hull_vertices_m @ self.origin[:3, :3].T + self.origin[:3, 3]

    def bounding_capsule(self) -> tuple[np.ndarray, np.ndarray, float]:
        """A capsule containing the shape: segment end points (3,), (3,) in the link frame, radius (m).

        Exact for capsules and spheres; conservative for cylinders (rounded ends), boxes (segment
        along the longest edge, radius the half-diagonal of the other two) and meshes (segment along the hull's
        principal axis, radius its farthest vertex from that segment).
        """
        if self.kind == "mesh":
            return _points_capsule(self.hull_in_link_frame())
        rotation, centre = self.origin[:3, :3], self.origin[:3, 3]
        if self.kind == "sphere":
            return centre.copy(), centre.copy(), self.radius_m
        if self.kind in ("capsule", "cylinder"):
            half_axis = rotation[:, 2] * (self.length_m / 2.0)
            return centre - half_axis, centre + half_axis, self.radius_m
        size = np.asarray(self.size_m, dtype=float)
        longest = int(np.argmax(size))
        others = [i for i in range(3) if i != longest]
        half_axis = rotation[:, longest] * (size[longest] / 2.0)
        radius = float(np.hypot(size[others[0]], size[others[1]]) / 2.0)
        return centre - half_axis, centre + half_axis, radius


def _points_capsule(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """A capsule containing points (N, 3): its segment on their principal axis, shortened at each end by their
    largest distance from that axis, and its radius their largest distance from the segment."""
    centre = points.mean(axis=0)
    centred = points - centre
    axis = np.linalg.svd(centred, full_matrices=False)[2][0] if len(points) > 1 else np.array([0.0, 0.0, 1.0])
    along = centred @ axis
    radial = float(np.linalg.norm(centred - along[:, None] * axis, axis=1).max())
    middle = (along.min() + along.max()) / 2
    low, high = min(along.min() + radial, middle), max(along.max() - radial, middle)
    a, b = centre + low * axis, centre + high * axis
    segment = b - a
    length2 = float(segment @ segment)
    t = np.clip((points - a) @ segment / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(points))
    return a, b, float(np.linalg.norm(points - (a + t[:, None] * segment), axis=1).max()) + 1e-9
