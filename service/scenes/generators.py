"""Seeded random scenes like the paper's (c2g-HOF): circles around a planar arm, cuboids on a table.

Every generator is a pure function of its seed and options: the same seed gives an identical workspace
(same fingerprint). Robot base at the origin; for 3-D scenes the table top is z = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from service.errors import InvalidWorkspaceError
from service.workspace.primitives import Box, Circle
from service.workspace.workspace import MAX_POINTS, Workspace

__all__ = [
    "MAX_TRIES_PER_OBSTACLE",
    "CirclesSceneOptions",
    "TableCuboidsOptions",
    "random_circles",
    "random_table_cuboids",
]

MAX_TRIES_PER_OBSTACLE = 1000
"""Rejection-sampling attempts for one obstacle before giving up."""


def _check_range(
    cls: str, lo_name: str, lo: float, hi_name: str, hi: float, minimum: float = 0.0, strict: bool = True
) -> None:
    for name, v in ((lo_name, lo), (hi_name, hi)):
        if not math.isfinite(v) or (v <= minimum if strict else v < minimum):
            relation = ">" if strict else ">="
            raise InvalidWorkspaceError(f"{cls}.{name} must be finite and {relation} {minimum}; got {v}")
    if lo > hi:
        raise InvalidWorkspaceError(f"{cls}.{lo_name} must be <= {hi_name}; got {lo} > {hi}")


def _check_counts(cls: str, lo_name: str, lo: int, hi_name: str, hi: int, n_points: int) -> None:
    for name, v in ((lo_name, lo), (hi_name, hi), ("n_points", n_points)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise InvalidWorkspaceError(f"{cls}.{name} must be an integer >= 1; got {v!r}")
    if lo > hi:
        raise InvalidWorkspaceError(f"{cls}.{lo_name} must be <= {hi_name}; got {lo} > {hi}")
    if not hi <= n_points <= MAX_POINTS:
        raise InvalidWorkspaceError(
            f"{cls}.n_points must be between {hi_name} ({hi}) and MAX_POINTS ({MAX_POINTS}); got {n_points}"
        )


def _check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InvalidWorkspaceError(f"seed must be a non-negative integer; got {seed!r}")
    return int(seed)


@dataclass(frozen=True)
class CirclesSceneOptions:
    """Random circles for the 2-link planar arm (two 0.5 m links at the origin, reach 1.0 m).

    Centres are uniform in [-extent_m, extent_m]^2; no circle comes within keepout_radius_m of the origin
    (|centre| - radius >= keepout).
    """

    n_circles_min: int = 3
    n_circles_max: int = 8
    radius_min_m: float = 0.05
    radius_max_m: float = 0.2
    extent_m: float = 1.1
    keepout_radius_m: float = 0.15
    n_points: int = 2048

    def __post_init__(self) -> None:
        c = "CirclesSceneOptions"
        _check_counts(
            c, "n_circles_min", self.n_circles_min, "n_circles_max", self.n_circles_max, self.n_points
        )
        _check_range(c, "radius_min_m", self.radius_min_m, "radius_max_m", self.radius_max_m)
        _check_range(c, "extent_m", self.extent_m, "extent_m", self.extent_m)
        _check_range(
            c,
            "keepout_radius_m",
            self.keepout_radius_m,
            "keepout_radius_m",
            self.keepout_radius_m,
            strict=False,
        )
        if self.extent_m * math.sqrt(2.0) - self.radius_min_m < self.keepout_radius_m:
            raise InvalidWorkspaceError(
                f"{c}: no circle fits outside keepout_radius_m ({self.keepout_radius_m}) with its centre "
                f"in the extent; expected keepout_radius_m <= extent_m * sqrt(2) - radius_min_m"
            )


@dataclass(frozen=True)
class TableCuboidsOptions:
    """Random boxes resting on the table (bottom face at z = 0) around an arm whose base is the z axis.

    Edge lengths (x, y) uniform in [size_min_m, size_max_m], heights in [height_min_m, height_max_m];
    the centre's horizontal distance from the base uniform in [r_min_m, r_max_m], its bearing uniform;
    yaw uniform in [0, π/2) when random_yaw. No footprint comes within keepout_radius_m of the z axis.
    """

    n_boxes_min: int = 3
    n_boxes_max: int = 6
    size_min_m: float = 0.08
    size_max_m: float = 0.3
    height_min_m: float = 0.08
    height_max_m: float = 0.5
    r_min_m: float = 0.25
    r_max_m: float = 0.75
    keepout_radius_m: float = 0.15
    random_yaw: bool = True
    n_points: int = 2048

    def __post_init__(self) -> None:
        c = "TableCuboidsOptions"
        _check_counts(c, "n_boxes_min", self.n_boxes_min, "n_boxes_max", self.n_boxes_max, self.n_points)
        _check_range(c, "size_min_m", self.size_min_m, "size_max_m", self.size_max_m)
        _check_range(c, "height_min_m", self.height_min_m, "height_max_m", self.height_max_m)
        _check_range(c, "r_min_m", self.r_min_m, "r_max_m", self.r_max_m, strict=False)
        _check_range(
            c,
            "keepout_radius_m",
            self.keepout_radius_m,
            "keepout_radius_m",
            self.keepout_radius_m,
            strict=False,
        )
        # The smallest box at the largest radius must clear the keepout (half-diagonal is the worst case).
        if self.r_max_m - self.size_min_m / math.sqrt(2.0) < self.keepout_radius_m:
            raise InvalidWorkspaceError(
                f"{c}: r_max_m ({self.r_max_m}) is too small for any box to clear keepout_radius_m "
                f"({self.keepout_radius_m}); expected r_max_m >= keepout_radius_m + size_min_m / sqrt(2)"
            )


def random_circles(seed: int, options: CirclesSceneOptions | None = None) -> Workspace:
    """A dim-2 workspace of random Circles (see CirclesSceneOptions), sampled with `seed`."""
    opts = options if options is not None else CirclesSceneOptions()
    rng = np.random.default_rng(_check_seed(seed))
    n = int(rng.integers(opts.n_circles_min, opts.n_circles_max + 1))
    circles: list[Circle] = []
    for i in range(n):
        for _ in range(MAX_TRIES_PER_OBSTACLE):
            radius = float(rng.uniform(opts.radius_min_m, opts.radius_max_m))
            centre = rng.uniform(-opts.extent_m, opts.extent_m, size=2)
            if float(np.hypot(*centre)) - radius >= opts.keepout_radius_m:
                circles.append(Circle(center_m=tuple(centre), radius_m=radius))
                break
        else:
            raise InvalidWorkspaceError(
                f"could not place circle {i} outside keepout_radius_m={opts.keepout_radius_m} after "
                f"{MAX_TRIES_PER_OBSTACLE} tries (seed {seed}); expected options that leave room"
            )
    return Workspace.from_primitives(circles, n_points=opts.n_points, seed=int(rng.integers(2**63 - 1)))


def random_table_cuboids(seed: int, options: TableCuboidsOptions | None = None) -> Workspace:
    """A dim-3 workspace of random Boxes on the table (see TableCuboidsOptions), sampled with `seed`."""
    opts = options if options is not None else TableCuboidsOptions()
    rng = np.random.default_rng(_check_seed(seed))
    n = int(rng.integers(opts.n_boxes_min, opts.n_boxes_max + 1))
    boxes: list[Box] = []
    for i in range(n):
        for _ in range(MAX_TRIES_PER_OBSTACLE):
            sx, sy = rng.uniform(opts.size_min_m, opts.size_max_m, size=2)
            height = float(rng.uniform(opts.height_min_m, opts.height_max_m))
            r = float(rng.uniform(opts.r_min_m, opts.r_max_m))
            bearing = float(rng.uniform(0.0, 2.0 * math.pi))
            yaw = float(rng.uniform(0.0, 0.5 * math.pi)) if opts.random_yaw else 0.0
            box = Box(
                center_m=(r * math.cos(bearing), r * math.sin(bearing), 0.5 * height),
                size_m=(float(sx), float(sy), height),
                yaw_rad=yaw,
            )
            # At mid-height the 3-D box SDF equals the footprint's 2-D distance to the z axis when outside.
            if float(box.signed_distance(np.array([[0.0, 0.0, 0.5 * height]]))[0]) >= opts.keepout_radius_m:
                boxes.append(box)
                break
        else:
            raise InvalidWorkspaceError(
                f"could not place box {i} outside keepout_radius_m={opts.keepout_radius_m} after "
                f"{MAX_TRIES_PER_OBSTACLE} tries (seed {seed}); expected options that leave room"
            )
    return Workspace.from_primitives(boxes, n_points=opts.n_points, seed=int(rng.integers(2**63 - 1)))

