"""`Workspace`: an obstacle point cloud (robot base frame, metres) plus the primitives it came from."""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from service.errors import InvalidPointCloudError, InvalidPrimitiveError, InvalidWorkspaceError
from service.workspace.primitives import COORDINATE_LIMIT_M, PRIMITIVE_TYPES, Primitive, primitive_from_dict

__all__ = ["MAX_POINTS", "Workspace"]

MAX_POINTS = 200_000
"""Largest accepted point cloud (rows)."""

_PRIMITIVE_CLASSES = tuple(PRIMITIVE_TYPES.values())


def _check_dim(dim: Any) -> int:
    if isinstance(dim, bool) or dim not in (2, 3):
        raise InvalidWorkspaceError(f"workspace dim must be 2 or 3; got {dim!r}")
    return int(dim)


def _validate_points(points: Any, dim: int) -> np.ndarray:
    """Return a fresh, read-only, C-contiguous float64 (N, dim) copy of `points` or raise.

    For dim=2, (N, 3) input is accepted and its z column dropped.
    """
    accepted = "(N, 2) or (N, 3)" if dim == 2 else "(N, 3)"
    try:
        arr = np.array(points, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise InvalidPointCloudError(f"points must be a numeric array of shape {accepted}; {exc}") from None
    if arr.size == 0 and arr.ndim in (1, 2) and (arr.ndim == 1 or arr.shape[0] == 0):
        raise InvalidPointCloudError("point cloud is empty; expected at least 1 point")
    if arr.ndim != 2 or arr.shape[1] not in ((2, 3) if dim == 2 else (3,)):
        raise InvalidPointCloudError(f"points must have shape {accepted} for dim={dim}; got {arr.shape}")
    if arr.shape[0] > MAX_POINTS:
        raise InvalidPointCloudError(
            f"point cloud has {arr.shape[0]} points; expected at most MAX_POINTS = {MAX_POINTS}"
        )
    arr = np.ascontiguousarray(arr[:, :dim])
    bad_rows = ~np.all(np.isfinite(arr), axis=1)
    if bad_rows.any():
        raise InvalidPointCloudError(
            f"points must be finite; {int(bad_rows.sum())} of {arr.shape[0]} rows contain NaN or inf "
            f"(first bad row index {int(np.argmax(bad_rows))})"
        )
    far_rows = np.abs(arr).max(axis=1) > COORDINATE_LIMIT_M
    if far_rows.any():
        first = int(np.argmax(far_rows))
        raise InvalidPointCloudError(
            f"points must lie within ±{COORDINATE_LIMIT_M:g} m of the robot base on every axis; "
            f"{int(far_rows.sum())} of {arr.shape[0]} rows do not (first: row {first}, {arr[first].tolist()})"
        )
    arr.flags.writeable = False
    return arr


def _canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


def _allocate(areas: Sequence[float], n_points: int) -> list[int]:
    """Split `n_points` proportionally to `areas`, at least 1 each, summing exactly to `n_points`.

    Largest-remainder rounding; ties go to the earlier primitive, so the split is deterministic.
    """
    k = len(areas)
    a = np.asarray(areas, dtype=np.float64)
    quota = (n_points - k) * a / a.sum()
    counts = np.floor(quota).astype(np.int64)
    short = (n_points - k) - int(counts.sum())
    order = np.argsort(-(quota - counts), kind="stable")
    counts[order[:short]] += 1
    return [int(c) + 1 for c in counts]


@dataclass(frozen=True, eq=False)
class Workspace:
    """Obstacle point cloud and (optionally) the primitives it was sampled from.

    points_m: (N, dim) float64, read-only, metres in the robot base frame.
    primitives: tuple of primitives of dimension `dim` (empty for a sensor cloud).
    dim: 2 (planar robot, top view) or 3.
    Build with `from_points` or `from_primitives`; direct construction validates the same way.
    """

    points_m: np.ndarray
    primitives: tuple[Primitive, ...] = ()
    dim: int = 3

    def __post_init__(self) -> None:
        dim = _check_dim(self.dim)
        object.__setattr__(self, "dim", dim)
        object.__setattr__(self, "points_m", _validate_points(self.points_m, dim))
        prims = tuple(self.primitives)
        for i, prim in enumerate(prims):
            if not isinstance(prim, _PRIMITIVE_CLASSES):
                raise InvalidPrimitiveError(
                    f"primitives[{i}] must be one of Box, Sphere, Cylinder, Circle; got {type(prim).__name__}"
                )
            if prim.dim != dim:
                raise InvalidWorkspaceError(
                    f"primitives[{i}] ({prim.type_name}) is {prim.dim}-D; expected {dim}-D primitives "
                    f"for a dim={dim} workspace"
                )
        object.__setattr__(self, "primitives", prims)

    @classmethod
    def from_points(cls, points: Any, dim: int = 3) -> Workspace:
        """Workspace from a sensor cloud: (N, 3), or for dim=2 (N, 2) or (N, 3) with z dropped."""
        return cls(points_m=points, primitives=(), dim=dim)

    @classmethod
    def from_primitives(
        cls, primitives: Iterable[Primitive], n_points: int = 2048, seed: int = 0
    ) -> Workspace:
        """Sample `n_points` surface points from `primitives`, split by surface area (>= 1 each).

        Deterministic: the same primitives, n_points and seed give the same points.
        """
        prims = tuple(primitives)
        if not prims:
            raise InvalidWorkspaceError("from_primitives needs at least 1 primitive; got none")
        for i, prim in enumerate(prims):
            if not isinstance(prim, _PRIMITIVE_CLASSES):
                raise InvalidPrimitiveError(
                    f"primitives[{i}] must be one of Box, Sphere, Cylinder, Circle; got {type(prim).__name__}"
                )
        dims = sorted({p.dim for p in prims})
        if len(dims) > 1:
            raise InvalidWorkspaceError(
                "primitives must all have the same dim (Circle is 2-D; Box, Sphere, Cylinder are 3-D); "
                f"got a mix of dims {dims}"
            )
        if isinstance(n_points, bool) or not isinstance(n_points, int | np.integer):
            raise InvalidWorkspaceError(f"n_points must be an integer; got {n_points!r}")
        if not len(prims) <= n_points <= MAX_POINTS:
            raise InvalidWorkspaceError(
                f"n_points must be between the number of primitives ({len(prims)}) and "
                f"MAX_POINTS = {MAX_POINTS}; got {n_points}"
            )
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise InvalidWorkspaceError(f"seed must be a non-negative integer; got {seed!r}")
        rng = np.random.default_rng(int(seed))
        counts = _allocate([p.surface_area_m2() for p in prims], int(n_points))
        points = np.concatenate([p.sample_surface(c, rng) for p, c in zip(prims, counts, strict=True)])
        return cls(points_m=points, primitives=prims, dim=dims[0])

    @property
    def n_points(self) -> int:
        return int(self.points_m.shape[0])

    @functools.cached_property
    def fingerprint(self) -> str:
        """Hex sha256 of the dim, the points in integer micrometres (rows sorted), and the primitives.

        Independent of row order and primitive order; a point moving by >= 1 µm changes it.
        """
        q = np.ascontiguousarray(np.rint(self.points_m * 1e6).astype("<i8"))
        q = q[np.lexsort(q.T[::-1])]
        prims = sorted(_canonical_json(p.to_dict()) for p in self.primitives)
        h = hashlib.sha256()
        h.update(f"c2g-workspace-v1;dim={self.dim};n={q.shape[0]};".encode())
        h.update(q.tobytes())
        h.update(("[" + ",".join(prims) + "]").encode())
        return h.hexdigest()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: {"dim", "points_m": [[...], ...], "primitives": [primitive dicts]}."""
        return {
            "dim": self.dim,
            "points_m": self.points_m.tolist(),
            "primitives": [p.to_dict() for p in self.primitives],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Workspace:
        """Inverse of `to_dict`; "primitives" and "dim" are optional (defaults: none, 3)."""
        if not isinstance(d, Mapping) or "points_m" not in d:
            raise InvalidWorkspaceError(
                "a workspace dict needs a 'points_m' key (and optional 'dim', 'primitives')"
            )
        prims = d.get("primitives") or ()
        if not isinstance(prims, list | tuple):
            raise InvalidWorkspaceError(
                f"'primitives' must be a list of primitive dicts; got {type(prims).__name__}"
            )
        return cls(
            points_m=d["points_m"],
            primitives=tuple(primitive_from_dict(p) for p in prims),
            dim=d.get("dim", 3),
        )

    def __repr__(self) -> str:
        return (
            f"Workspace(dim={self.dim}, n_points={self.n_points}, primitives={len(self.primitives)}, "
            f"fingerprint={self.fingerprint[:12]})"
        )
