"""Options shared by the exact (FCL) and fast (batched numpy) collision checkers."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CollisionOptions:
    """How obstacles and the robot are modelled for collision checking.

    point_radius_m: each point of a sensor cloud is an obstacle sphere of this radius (used when the
        workspace has no primitives; with primitives, the exact shapes are the obstacles).
    grid_resolution_m: voxel size of the fast checker's distance grid (3-D robots).
    grid_resolution_2d_m: the same for top-view planar robots.
    sphere_overshoot_m: the fast checker covers each link capsule with spheres whose radius exceeds
        the capsule's by at most this much (its only source of false "colliding" answers).
    """

    point_radius_m: float = 0.01
    grid_resolution_m: float = 0.02
    grid_resolution_2d_m: float = 0.01
    sphere_overshoot_m: float = 0.002

    def __post_init__(self) -> None:
        for name in ("point_radius_m", "grid_resolution_m", "grid_resolution_2d_m", "sphere_overshoot_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0 and value < 1.0):
                raise ValueError(f"CollisionOptions.{name} must be a positive length below 1 m; got {value!r}")
