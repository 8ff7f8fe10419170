"""Collision primitives attached to robot links, and their bounding capsules.

URDF has no capsule element, so a capsule is written as a cylinder plus one sphere of the same radius
at each end of its axis; the loader merges those three elements into one ``LinkShape(kind="capsule")``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

ShapeKind = Literal["capsule", "cylinder", "sphere", "box"]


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

    def bounding_capsule(self) -> tuple[np.ndarray, np.ndarray, float]:
        """A capsule containing the shape: segment end points (3,), (3,) in the link frame, radius (m).

        Exact for capsules and spheres; conservative for cylinders (rounded ends) and boxes (segment
        along the longest edge, radius the half-diagonal of the other two).
        """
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
