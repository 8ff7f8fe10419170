"""Obstacle primitives: box, sphere, cylinder (3-D) and circle (2-D), with exact signed distances.

All lengths in metres, angles in radians, in the robot base frame (z up). Signed distances are exact
Euclidean distances to the surface, negative inside. Surface samples are drawn analytically (uniform
by area) so that they lie exactly on the surface.

Each primitive class carries every form of itself the service needs, so that a new primitive is added here
(and registered in ``PRIMITIVE_CLASSES``): its record form (``to_dict``/``primitive_from_dict``: Redis records,
and canonical for workspace fingerprints), its API and viewer form (``api_key`` plus ``to_api``/``from_api``, field
names ``API_FIELDS``), its FCL geometry and pose (``fcl_geometry``, ``pose``) and its row of the compiled
checkers' arrays (``kernel_row``; ``kernel_kind`` selects the formula in
``service.collision.geometry_kernels.primitive_clearance``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, dataclass, fields
from typing import Any, ClassVar

import fcl
import numpy as np

from service.errors import InvalidPointCloudError, InvalidPrimitiveError

__all__ = [
    "COORDINATE_LIMIT_M",
    "PRIMITIVE_CLASSES",
    "PRIMITIVE_TYPES",
    "Box",
    "Circle",
    "Cylinder",
    "Primitive",
    "Sphere",
    "api_primitive_type",
    "primitive_from_api",
    "primitive_from_dict",
    "signed_distance_to_primitives",
]


PLANAR_CIRCLE_HEIGHT_M = 1.0
"""Height (m) of the FCL cylinder a circle of a top-view workspace becomes."""

COORDINATE_LIMIT_M = 1000.0
"""Every obstacle coordinate (points, primitive centres, sizes and extents) must lie within ±1,000 m of the robot
base: far beyond any arm's reach, and well inside what FCL's bounding-volume arithmetic handles (its tree set-up
overflows, and the process dies, near 1e200 m)."""


def _check_extent(cls_name: str, center_m: tuple[float, ...], half_extent_m: float) -> None:
    """Raise InvalidPrimitiveError unless the primitive's bounding box lies within ±COORDINATE_LIMIT_M."""
    reach = max(abs(c) for c in center_m) + half_extent_m
    if not reach <= COORDINATE_LIMIT_M:
        raise InvalidPrimitiveError(
            f"{cls_name} reaches {reach:.6g} m from the base; expected obstacles within ±{COORDINATE_LIMIT_M:g} m "
            f"on every axis (centre ± half-size)")


def _finite_float(cls_name: str, field: str, value: Any) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InvalidPrimitiveError(f"{cls_name}.{field} must be a finite number; got {value!r}") from None
    if not math.isfinite(out):
        raise InvalidPrimitiveError(f"{cls_name}.{field} must be a finite number; got {out}")
    return out


def _positive_float(cls_name: str, field: str, value: Any) -> float:
    out = _finite_float(cls_name, field, value)
    if out <= 0.0:
        raise InvalidPrimitiveError(f"{cls_name}.{field} must be > 0 (metres); got {out}")
    return out


def _vector(cls_name: str, field: str, value: Any, length: int, positive: bool = False) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidPrimitiveError(
            f"{cls_name}.{field} must be {length} finite numbers; got {value!r}"
        ) from None
    if arr.shape != (length,):
        raise InvalidPrimitiveError(f"{cls_name}.{field} must have shape ({length},); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidPrimitiveError(f"{cls_name}.{field} must be finite; got {arr.tolist()}")
    if positive and not np.all(arr > 0.0):
        raise InvalidPrimitiveError(f"{cls_name}.{field} must be all > 0 (metres); got {arr.tolist()}")
    return tuple(float(x) for x in arr)


def _query_points(points: Any, dim: int, cls_name: str) -> np.ndarray:
    """Return `points` as a float64 (M, dim) array or raise InvalidPointCloudError."""
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidPointCloudError(
            f"query points for {cls_name} must be a numeric (M, {dim}) array"
        ) from None
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InvalidPointCloudError(
            f"query points for {cls_name} must have shape (M, {dim}); got {arr.shape}"
        )
    return arr


def _check_n(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise InvalidPrimitiveError(f"number of surface samples must be an integer >= 0; got {n!r}")
    return int(n)


def _unit_vectors(n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) uniformly distributed unit vectors."""
    v = rng.standard_normal((n, 3))
    norms = np.linalg.norm(v, axis=1, keepdims=True)
    # A zero draw has probability zero; guard anyway.
    v[norms[:, 0] == 0.0] = (0.0, 0.0, 1.0)
    norms[norms == 0.0] = 1.0
    return v / norms


KernelRow = tuple[int, tuple[float, float, float], tuple[float, float]]
"""A primitive in the compiled checkers' arrays: (kind, size (3,), (cos, sin) of the yaw); see geometry_kernels."""


class _PrimitiveForms:
    """The forms every primitive shares, derived from its dataclass fields: record dict and API dict.

    ``API_FIELDS`` maps the API's field names to the dataclass's (``{"center": "center_m", ...}``); a field with a
    default is optional in both forms."""

    type_name: ClassVar[str]
    api_key: ClassVar[str]
    dim: ClassVar[int]
    kernel_kind: ClassVar[int]
    API_FIELDS: ClassVar[dict[str, str]]

    def fcl_geometry(self) -> fcl.CollisionGeometry:
        """The FCL shape in its own frame (placed by ``pose``)."""
        raise NotImplementedError

    def kernel_row(self) -> KernelRow:
        """The primitive's row of the compiled checkers' arrays (its centre is ``pose``'s translation)."""
        raise NotImplementedError

    def _value(self, name: str) -> Any:
        value = getattr(self, name)
        return list(value) if isinstance(value, tuple) else value

    def to_dict(self) -> dict[str, Any]:
        """The record form: ``{"type": type_name, <field>: value}`` (canonical for fingerprints)."""
        return {"type": self.type_name, **{f.name: self._value(f.name) for f in fields(self)}}

    def to_api(self) -> dict[str, Any]:
        """The API's (and the viewer's) form, one item of the workspace's ``api_key`` list."""
        return {api: self._value(name) for api, name in self.API_FIELDS.items()}

    @classmethod
    def from_api(cls, values: Mapping[str, Any]) -> Any:
        """Inverse of ``to_api``: API field names → the primitive (omitted optional fields take their defaults)."""
        return cls(**{name: values[api] for api, name in cls.API_FIELDS.items() if api in values})

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Rotation (3, 3) and translation (3,) of the FCL geometry in the base frame (2-D centres at z = 0)."""
        centre = np.zeros(3)
        centre[:len(self.center_m)] = self.center_m
        return np.eye(3), centre

    def fcl_object(self) -> fcl.CollisionObject:
        """The FCL collision object: ``fcl_geometry()`` at ``pose()``."""
        return fcl.CollisionObject(self.fcl_geometry(), fcl.Transform(*self.pose()))


@dataclass(frozen=True)
class Box(_PrimitiveForms):
    """Box centred at `center_m` with full edge lengths `size_m`, rotated by `yaw_rad` about z."""

    center_m: tuple[float, float, float]
    size_m: tuple[float, float, float]
    yaw_rad: float = 0.0

    type_name: ClassVar[str] = "box"
    api_key: ClassVar[str] = "boxes"
    dim: ClassVar[int] = 3
    kernel_kind: ClassVar[int] = 0
    API_FIELDS: ClassVar[dict[str, str]] = {"center": "center_m", "size": "size_m", "yaw": "yaw_rad"}

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _vector("Box", "center_m", self.center_m, 3))
        object.__setattr__(self, "size_m", _vector("Box", "size_m", self.size_m, 3, positive=True))
        object.__setattr__(self, "yaw_rad", _finite_float("Box", "yaw_rad", self.yaw_rad))
        _check_extent("Box", self.center_m, self.bounding_radius_m)

    def _to_local(self, points: np.ndarray) -> np.ndarray:
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        d = points - np.asarray(self.center_m)
        # Apply R(-yaw) to the horizontal part.
        return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)

    def _to_world(self, local: np.ndarray) -> np.ndarray:
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        x, y = c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1]
        return np.stack([x, y, local[:, 2]], axis=1) + np.asarray(self.center_m)

    def signed_distance(self, points: Any) -> np.ndarray:
        """(M, 3) points -> (M,) signed distance in metres (negative inside)."""
        p = self._to_local(_query_points(points, 3, "Box"))
        q = np.abs(p) - 0.5 * np.asarray(self.size_m)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return outside + inside

    @property
    def bounding_radius_m(self) -> float:
        """Radius of the smallest sphere about ``center_m`` that holds the box."""
        return 0.5 * math.hypot(*self.size_m)

    def surface_area_m2(self) -> float:
        a, b, c = self.size_m
        return 2.0 * (a * b + b * c + a * c)

    def sample_surface(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) points uniformly distributed (by area) on the six faces."""
        n = _check_n(n)
        half = 0.5 * np.asarray(self.size_m)
        a, b, c = self.size_m
        face_axis_area = np.array([b * c, a * c, a * b])  # area of a face normal to x, y, z
        axis = rng.choice(3, size=n, p=face_axis_area / face_axis_area.sum())
        sign = rng.choice(np.array([-1.0, 1.0]), size=n)
        local = rng.uniform(-1.0, 1.0, size=(n, 3)) * half
        rows = np.arange(n)
        local[rows, axis] = sign * half[axis]
        return self._to_world(local)

    def fcl_geometry(self) -> fcl.Box:
        return fcl.Box(*self.size_m)

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Rotation (3, 3) by ``yaw_rad`` about z and translation ``center_m`` (3,)."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.asarray(self.center_m, dtype=float)

    def kernel_row(self) -> KernelRow:
        return self.kernel_kind, self.size_m, (math.cos(self.yaw_rad), math.sin(self.yaw_rad))


@dataclass(frozen=True)
class Sphere(_PrimitiveForms):
    """Sphere centred at `center_m` with radius `radius_m`."""

    center_m: tuple[float, float, float]
    radius_m: float

    type_name: ClassVar[str] = "sphere"
    api_key: ClassVar[str] = "spheres"
    dim: ClassVar[int] = 3
    kernel_kind: ClassVar[int] = 1
    API_FIELDS: ClassVar[dict[str, str]] = {"center": "center_m", "radius": "radius_m"}

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _vector("Sphere", "center_m", self.center_m, 3))
        object.__setattr__(self, "radius_m", _positive_float("Sphere", "radius_m", self.radius_m))
        _check_extent("Sphere", self.center_m, self.bounding_radius_m)

    def signed_distance(self, points: Any) -> np.ndarray:
        """(M, 3) points -> (M,) signed distance in metres (negative inside)."""
        p = _query_points(points, 3, "Sphere")
        return np.linalg.norm(p - np.asarray(self.center_m), axis=1) - self.radius_m

    @property
    def bounding_radius_m(self) -> float:
        return self.radius_m

    def surface_area_m2(self) -> float:
        return 4.0 * math.pi * self.radius_m**2

    def sample_surface(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) points uniformly distributed on the sphere."""
        n = _check_n(n)
        return np.asarray(self.center_m) + self.radius_m * _unit_vectors(n, rng)

    def fcl_geometry(self) -> fcl.Sphere:
        return fcl.Sphere(self.radius_m)

    def kernel_row(self) -> KernelRow:
        return self.kernel_kind, (self.radius_m, 0.0, 0.0), (1.0, 0.0)


@dataclass(frozen=True)
class Cylinder(_PrimitiveForms):
    """Cylinder with its axis along z, centred at `center_m`, radius `radius_m`, full height `height_m`."""

    center_m: tuple[float, float, float]
    radius_m: float
    height_m: float

    type_name: ClassVar[str] = "cylinder"
    api_key: ClassVar[str] = "cylinders"
    dim: ClassVar[int] = 3
    kernel_kind: ClassVar[int] = 2
    API_FIELDS: ClassVar[dict[str, str]] = {"center": "center_m", "radius": "radius_m", "height": "height_m"}

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _vector("Cylinder", "center_m", self.center_m, 3))
        object.__setattr__(self, "radius_m", _positive_float("Cylinder", "radius_m", self.radius_m))
        object.__setattr__(self, "height_m", _positive_float("Cylinder", "height_m", self.height_m))
        _check_extent("Cylinder", self.center_m, self.bounding_radius_m)

    def signed_distance(self, points: Any) -> np.ndarray:
        """(M, 3) points -> (M,) signed distance in metres (negative inside)."""
        p = _query_points(points, 3, "Cylinder") - np.asarray(self.center_m)
        q = np.stack([np.hypot(p[:, 0], p[:, 1]) - self.radius_m, np.abs(p[:, 2]) - 0.5 * self.height_m], 1)
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)

    @property
    def bounding_radius_m(self) -> float:
        return math.hypot(self.radius_m, 0.5 * self.height_m)

    def surface_area_m2(self) -> float:
        r, h = self.radius_m, self.height_m
        return 2.0 * math.pi * r * h + 2.0 * math.pi * r * r

    def sample_surface(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) points uniformly distributed (by area) on the side and the two caps."""
        n = _check_n(n)
        r, h = self.radius_m, self.height_m
        side_area, cap_area = 2.0 * math.pi * r * h, math.pi * r * r
        part = rng.choice(3, size=n, p=np.array([side_area, cap_area, cap_area]) / (side_area + 2 * cap_area))
        theta = rng.uniform(0.0, 2.0 * math.pi, size=n)
        rho = np.where(part == 0, r, r * np.sqrt(rng.uniform(0.0, 1.0, size=n)))
        cap_z = np.where(part == 1, 0.5 * h, -0.5 * h)
        z = np.where(part == 0, rng.uniform(-0.5 * h, 0.5 * h, size=n), cap_z)
        local = np.stack([rho * np.cos(theta), rho * np.sin(theta), z], axis=1)
        return local + np.asarray(self.center_m)

    def fcl_geometry(self) -> fcl.Cylinder:
        """FCL's cylinder: axis along its local z, which ``pose`` leaves the base frame's z."""
        return fcl.Cylinder(self.radius_m, self.height_m)

    def kernel_row(self) -> KernelRow:
        return self.kernel_kind, (self.radius_m, self.height_m, 0.0), (1.0, 0.0)


@dataclass(frozen=True)
class Circle(_PrimitiveForms):
    """Disc in the plane (planar robot, top view) centred at `center_m` (2,) with radius `radius_m`."""

    center_m: tuple[float, float]
    radius_m: float

    type_name: ClassVar[str] = "circle"
    api_key: ClassVar[str] = "spheres"  # a sphere with a 2-D centre in the API
    dim: ClassVar[int] = 2
    kernel_kind: ClassVar[int] = 3
    API_FIELDS: ClassVar[dict[str, str]] = {"center": "center_m", "radius": "radius_m"}

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _vector("Circle", "center_m", self.center_m, 2))
        object.__setattr__(self, "radius_m", _positive_float("Circle", "radius_m", self.radius_m))
        _check_extent("Circle", self.center_m, self.bounding_radius_m)

    def signed_distance(self, points: Any) -> np.ndarray:
        """(M, 2) points -> (M,) signed distance in metres (negative inside)."""
        p = _query_points(points, 2, "Circle")
        return np.linalg.norm(p - np.asarray(self.center_m), axis=1) - self.radius_m

    @property
    def bounding_radius_m(self) -> float:
        return self.radius_m

    def surface_area_m2(self) -> float:
        """The circumference (the 'surface' of a 2-D shape), in metres."""
        return 2.0 * math.pi * self.radius_m

    def sample_surface(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 2) points uniformly distributed on the circumference."""
        n = _check_n(n)
        theta = rng.uniform(0.0, 2.0 * math.pi, size=n)
        return np.asarray(self.center_m) + self.radius_m * np.stack([np.cos(theta), np.sin(theta)], axis=1)

    def fcl_geometry(self) -> fcl.Cylinder:
        """A cylinder through z = 0, PLANAR_CIRCLE_HEIGHT_M tall (the planar robot's links lie at z = 0)."""
        return fcl.Cylinder(self.radius_m, PLANAR_CIRCLE_HEIGHT_M)

    def kernel_row(self) -> KernelRow:
        return self.kernel_kind, (self.radius_m, 0.0, 0.0), (1.0, 0.0)


Primitive = Box | Sphere | Cylinder | Circle
PRIMITIVE_CLASSES: tuple[type, ...] = (Box, Sphere, Cylinder, Circle)
"""Every primitive, in the order the API lists its forms (boxes before spheres: the order of sampled points)."""
PRIMITIVE_TYPES: dict[str, type] = {cls.type_name: cls for cls in PRIMITIVE_CLASSES}
_API_TYPES: dict[tuple[str, int], type] = {(cls.api_key, cls.dim): cls for cls in PRIMITIVE_CLASSES}


def primitive_from_dict(d: Mapping[str, Any]) -> Primitive:
    """Build a primitive from `to_dict()` output: a mapping with a "type" key and the type's fields."""
    valid = ", ".join(PRIMITIVE_TYPES)
    if not isinstance(d, Mapping):
        raise InvalidPrimitiveError(f"a primitive must be a mapping with a 'type' key ({valid}); got {d!r}")
    kind = d.get("type")
    if kind not in PRIMITIVE_TYPES:
        raise InvalidPrimitiveError(f"unknown primitive type {kind!r}; expected one of: {valid}")
    cls = PRIMITIVE_TYPES[kind]
    names = tuple(f.name for f in fields(cls))
    required = tuple(f.name for f in fields(cls) if f.default is MISSING)
    missing = [k for k in required if k not in d]
    extra = sorted(set(d) - set(names) - {"type"})
    if missing or extra:
        raise InvalidPrimitiveError(
            f"{kind} expects fields {', '.join(names)}; "
            f"missing: {', '.join(missing) or 'none'}; unexpected: {', '.join(map(str, extra)) or 'none'}"
        )
    return cls(**{k: d[k] for k in names if k in d})


def api_primitive_type(api_key: str, dim: int) -> type | None:
    """The primitive class of the API's ``api_key`` list ("boxes", "spheres", ...) in ``dim`` (2 or 3), or None."""
    return _API_TYPES.get((api_key, dim))


def primitive_from_api(api_key: str, values: Mapping[str, Any]) -> Primitive:
    """The primitive of one item of the API's ``api_key`` list; its dimension is its centre's length."""
    dim = len(values["center"])
    cls = api_primitive_type(api_key, dim)
    if cls is None:
        raise InvalidPrimitiveError(f"{api_key} have no {dim}-D form; expected a centre of "
                                    f"{' or '.join(str(d) for key, d in _API_TYPES if key == api_key)} values")
    return cls.from_api(values)


def signed_distance_to_primitives(primitives: Iterable[Primitive], points: Any) -> np.ndarray:
    """(M, dim) points -> (M,) min signed distance over `primitives` (+inf everywhere if there are none)."""
    prims = tuple(primitives)
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2:
        raise InvalidPointCloudError(f"query points must have shape (M, dim); got {arr.shape}")
    out = np.full(arr.shape[0], np.inf)
    for prim in prims:
        out = np.minimum(out, prim.signed_distance(arr))
    return out
