"""Laws of the obstacle primitives: exact signed distances, surface sampling, validation, JSON round trip."""

from __future__ import annotations

import dataclasses
import json
import math

import fcl
import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from service.errors import C2GError, InvalidPointCloudError, InvalidPrimitiveError
from service.workspace import (
    Box,
    Circle,
    Cylinder,
    Sphere,
    primitive_from_dict,
    signed_distance_to_primitives,
)
from service.workspace.primitives import (
    PLANAR_CIRCLE_HEIGHT_M,
    PRIMITIVE_CLASSES,
    PRIMITIVE_TYPES,
    api_primitive_type,
    primitive_from_api,
)

PRIMITIVES = [
    Box(center_m=(0.3, -0.2, 0.1), size_m=(0.2, 0.4, 0.2)),
    Box(center_m=(-0.5, 0.4, 0.25), size_m=(0.1, 0.3, 0.5), yaw_rad=0.7),
    Box(center_m=(0.0, 0.0, 0.0), size_m=(1.0, 0.01, 0.3), yaw_rad=-2.5),
    Sphere(center_m=(0.1, 0.2, 0.3), radius_m=0.15),
    Cylinder(center_m=(0.4, 0.4, 0.2), radius_m=0.1, height_m=0.4),
    Cylinder(center_m=(-0.2, 0.1, 0.05), radius_m=0.3, height_m=0.1),
    Circle(center_m=(0.5, -0.6), radius_m=0.12),
]
IDS = [f"{p.type_name}{i}" for i, p in enumerate(PRIMITIVES)]


def _center(p) -> np.ndarray:
    return np.asarray(p.center_m)


@pytest.mark.parametrize("prim", PRIMITIVES, ids=IDS)
def test_surface_samples_have_zero_signed_distance(prim):
    pts = prim.sample_surface(500, np.random.default_rng(1))
    assert pts.shape == (500, prim.dim)
    assert np.max(np.abs(prim.signed_distance(pts))) < 1e-9


@pytest.mark.parametrize("prim", PRIMITIVES, ids=IDS)
def test_scaled_samples_are_inside_and_outside(prim):
    # Convex shapes about their centre: shrinking a surface point toward the centre lands strictly inside,
    # stretching it away lands strictly outside.
    surface = prim.sample_surface(300, np.random.default_rng(2))
    c = _center(prim)
    assert np.all(prim.signed_distance(c + 0.5 * (surface - c)) < 0.0)
    assert np.all(prim.signed_distance(c + 1.5 * (surface - c)) > 0.0)


@pytest.mark.parametrize("prim", PRIMITIVES, ids=IDS)
def test_sample_surface_is_seeded_and_sized(prim):
    a = prim.sample_surface(64, np.random.default_rng(7))
    b = prim.sample_surface(64, np.random.default_rng(7))
    c = prim.sample_surface(64, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert prim.sample_surface(0, np.random.default_rng(0)).shape == (0, prim.dim)
    with pytest.raises(InvalidPrimitiveError, match="integer >= 0"):
        prim.sample_surface(-1, np.random.default_rng(0))


def _box_mesh(box: Box) -> trimesh.Trimesh:
    transform = trimesh.transformations.rotation_matrix(box.yaw_rad, [0, 0, 1])
    transform[:3, 3] = box.center_m
    return trimesh.creation.box(extents=box.size_m, transform=transform)


@pytest.mark.parametrize("yaw", [0.0, 0.4, 1.3, -2.0])
def test_box_signed_distance_matches_mesh_brute_force(yaw):
    box = Box(center_m=(0.2, -0.1, 0.3), size_m=(0.3, 0.15, 0.4), yaw_rad=yaw)
    rng = np.random.default_rng(3)
    pts = rng.uniform(-0.6, 0.9, size=(400, 3))
    mesh = _box_mesh(box)
    expected = -trimesh.proximity.signed_distance(mesh, pts)  # trimesh: positive inside
    np.testing.assert_allclose(box.signed_distance(pts), expected, atol=1e-9)
    # Inside test, independently: project onto the yawed box axes.
    d = pts - np.asarray(box.center_m)
    axes = np.array([[math.cos(yaw), math.sin(yaw), 0.0], [-math.sin(yaw), math.cos(yaw), 0.0], [0, 0, 1.0]])
    inside = np.all(np.abs(d @ axes.T) < 0.5 * np.asarray(box.size_m), axis=1)
    assert inside.any() and (~inside).any()
    np.testing.assert_array_equal(box.signed_distance(pts) < 0, inside)
    assert math.isclose(box.surface_area_m2(), mesh.area, rel_tol=1e-12)


def test_box_quarter_turn_with_swapped_sizes_is_the_same_box():
    a = Box(center_m=(0.1, 0.2, 0.3), size_m=(0.2, 0.5, 0.1))
    b = Box(center_m=(0.1, 0.2, 0.3), size_m=(0.5, 0.2, 0.1), yaw_rad=math.pi / 2)
    pts = np.random.default_rng(4).uniform(-1, 1, size=(200, 3))
    np.testing.assert_allclose(a.signed_distance(pts), b.signed_distance(pts), atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(theta=st.floats(-math.pi, math.pi), yaw=st.floats(-math.pi, math.pi))
def test_box_distance_is_invariant_under_rotation_about_z(theta, yaw):
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    centre = np.array([0.3, -0.2, 0.1])
    a = Box(center_m=centre, size_m=(0.2, 0.4, 0.3), yaw_rad=yaw)
    b = Box(center_m=rot @ centre, size_m=(0.2, 0.4, 0.3), yaw_rad=yaw + theta)
    pts = np.random.default_rng(5).uniform(-1, 1, size=(50, 3))
    np.testing.assert_allclose(a.signed_distance(pts), b.signed_distance(pts @ rot.T), atol=1e-12)


def test_closed_form_values():
    assert Sphere((0, 0, 0), 0.5).signed_distance([[0, 0, 0], [2, 0, 0]]).tolist() == [-0.5, 1.5]
    assert Circle((1, 1), 0.25).signed_distance([[1, 1], [1, 2]]).tolist() == [-0.25, 0.75]
    cyl = Cylinder((0, 0, 1), radius_m=0.5, height_m=0.2)
    np.testing.assert_allclose(
        cyl.signed_distance([[0, 0, 1], [0, 0, 2], [1.5, 0, 1], [3.5, 0, 5.1]]), [-0.1, 0.9, 1.0, 5.0]
    )
    box = Box((0, 0, 0), (2, 2, 2))
    np.testing.assert_allclose(box.signed_distance([[0, 0, 0], [4, 5, 1]]), [-1.0, 5.0])
    assert math.isclose(Sphere((0, 0, 0), 2).surface_area_m2(), 16 * math.pi)
    assert math.isclose(Circle((0, 0), 2).surface_area_m2(), 4 * math.pi)
    assert math.isclose(Cylinder((0, 0, 0), 1, 3).surface_area_m2(), 8 * math.pi)


def test_cylinder_area_matches_fine_tessellation():
    cyl = Cylinder((0.0, 0.0, 0.0), radius_m=0.2, height_m=0.7)
    mesh = trimesh.creation.cylinder(radius=0.2, height=0.7, sections=1024)
    assert math.isclose(cyl.surface_area_m2(), mesh.area, rel_tol=1e-4)


def test_samples_are_spread_by_area():
    box = Box((0, 0, 0), (1.0, 2.0, 4.0))  # faces normal to x: 8 m², y: 4 m², z: 2 m²
    pts = box.sample_surface(20_000, np.random.default_rng(6))
    on_x = np.isclose(np.abs(pts[:, 0]), 0.5).mean()
    on_z = np.isclose(np.abs(pts[:, 2]), 2.0).mean()
    assert abs(on_x - 8 / 14) < 0.02 and abs(on_z - 2 / 14) < 0.02
    cyl = Cylinder((0, 0, 0), radius_m=1.0, height_m=1.0)  # side 2π, caps π each
    pts = cyl.sample_surface(20_000, np.random.default_rng(6))
    on_caps = np.isclose(np.abs(pts[:, 2]), 0.5).mean()
    assert abs(on_caps - 0.5) < 0.02


_coord = st.floats(-2.0, 2.0, allow_nan=False)
_size = st.floats(0.01, 1.0)


@st.composite
def _primitive(draw):
    kind = draw(st.sampled_from(["box", "sphere", "cylinder", "circle"]))
    if kind == "circle":
        return Circle((draw(_coord), draw(_coord)), draw(_size))
    centre = (draw(_coord), draw(_coord), draw(_coord))
    if kind == "box":
        return Box(centre, (draw(_size), draw(_size), draw(_size)), draw(st.floats(-4, 4)))
    if kind == "sphere":
        return Sphere(centre, draw(_size))
    return Cylinder(centre, draw(_size), draw(_size))


_xyz = st.lists(_coord, min_size=3, max_size=3)


@settings(max_examples=150, deadline=None)
@given(prim=_primitive(), p=_xyz, q=_xyz)
def test_signed_distance_is_1_lipschitz(prim, p, q):
    a, b = np.array([p[: prim.dim]]), np.array([q[: prim.dim]])
    gap = abs(prim.signed_distance(a)[0] - prim.signed_distance(b)[0])
    assert gap <= np.linalg.norm(a - b) + 1e-9


@settings(max_examples=60, deadline=None)
@given(prim=_primitive())
def test_dict_round_trip_through_json(prim):
    again = primitive_from_dict(json.loads(json.dumps(prim.to_dict())))
    assert again == prim and type(again) is type(prim)


def test_fields_are_tuples_of_floats():
    box = Box(np.array([1, 2, 3]), [0.1, 0.2, 0.3], np.float32(0.5))
    assert box.center_m == (1.0, 2.0, 3.0) and all(type(x) is float for x in box.center_m + box.size_m)
    assert type(box.yaw_rad) is float
    assert Box.dim == 3 and Circle((0, 0), 1).dim == 2
    assert hash(box) == hash(Box((1, 2, 3), (0.1, 0.2, 0.3), 0.5))


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Box((0, 0), (1, 1, 1)), r"Box\.center_m must have shape \(3,\); got shape \(2,\)"),
        (lambda: Box((0, 0, 0), (1, 0, 1)), r"Box\.size_m must be all > 0"),
        (lambda: Box((0, 0, 0), (1, -1, 1)), r"Box\.size_m must be all > 0"),
        (lambda: Box((0, math.nan, 0), (1, 1, 1)), r"Box\.center_m must be finite"),
        (lambda: Box((0, 0, 0), (1, 1, 1), math.inf), r"Box\.yaw_rad must be a finite number"),
        (lambda: Box((0, 0, 0), "abc"), r"Box\.size_m must be 3 finite numbers"),
        (lambda: Sphere((0, 0, 0), -0.1), r"Sphere\.radius_m must be > 0"),
        (lambda: Sphere((0, 0, 0), 0.0), r"Sphere\.radius_m must be > 0"),
        (lambda: Sphere((0, 0, 0), None), r"Sphere\.radius_m must be a finite number"),
        (lambda: Cylinder((0, 0, 0), 0.1, 0.0), r"Cylinder\.height_m must be > 0"),
        (lambda: Cylinder((0, 0, 0), math.nan, 1.0), r"Cylinder\.radius_m must be a finite number"),
        (lambda: Circle((0, 0, 0), 0.1), r"Circle\.center_m must have shape \(2,\); got shape \(3,\)"),
        (lambda: Circle((0, 0), -1.0), r"Circle\.radius_m must be > 0"),
    ],
)
def test_invalid_parameters_raise_with_what_was_expected(make, match):
    with pytest.raises(InvalidPrimitiveError, match=match) as info:
        make()
    assert isinstance(info.value, C2GError) and isinstance(info.value, ValueError)


def test_primitive_from_dict_errors():
    with pytest.raises(InvalidPrimitiveError, match="type 'cone'; expected one of: box, sphere"):
        primitive_from_dict({"type": "cone", "center_m": [0, 0, 0]})
    with pytest.raises(InvalidPrimitiveError, match="expected one of: box, sphere, cylinder, circle"):
        primitive_from_dict({"center_m": [0, 0, 0]})
    with pytest.raises(InvalidPrimitiveError, match="missing: radius_m"):
        primitive_from_dict({"type": "sphere", "center_m": [0, 0, 0]})
    with pytest.raises(InvalidPrimitiveError, match="unexpected: colour"):
        primitive_from_dict({"type": "circle", "center_m": [0, 0], "radius_m": 1, "colour": "red"})
    with pytest.raises(InvalidPrimitiveError, match="mapping"):
        primitive_from_dict([1, 2, 3])
    assert primitive_from_dict({"type": "box", "center_m": [0, 0, 0], "size_m": [1, 1, 1]}).yaw_rad == 0.0


def test_query_points_of_the_wrong_shape_raise():
    with pytest.raises(InvalidPointCloudError, match=r"shape \(M, 3\); got \(3,\)"):
        Sphere((0, 0, 0), 1).signed_distance([0, 0, 0])
    with pytest.raises(InvalidPointCloudError, match=r"shape \(M, 2\); got \(4, 3\)"):
        Circle((0, 0), 1).signed_distance(np.zeros((4, 3)))


def test_signed_distance_to_primitives_is_the_minimum():
    prims = [p for p in PRIMITIVES if p.dim == 3]
    pts = np.random.default_rng(9).uniform(-1, 1, size=(100, 3))
    expected = np.min([p.signed_distance(pts) for p in prims], axis=0)
    np.testing.assert_array_equal(signed_distance_to_primitives(prims, pts), expected)
    empty = signed_distance_to_primitives([], pts)
    assert empty.shape == (100,) and np.all(np.isposinf(empty))


@pytest.mark.parametrize("make", [
    lambda: Sphere(center_m=(0.0, 0.0, 0.0), radius_m=1e308),  # was an OverflowError (a 500 in the service)
    lambda: Box(center_m=(0.0, 0.0, 0.0), size_m=(1e308, 1.0, 1.0)),  # was a negative sample count
    lambda: Box(center_m=(999.9, 0.0, 0.0), size_m=(1.0, 1.0, 1.0)),
    lambda: Cylinder(center_m=(0.0, 0.0, 0.0), radius_m=0.5, height_m=2001.0),
    lambda: Circle(center_m=(-1e200, 0.0), radius_m=0.1),
])
def test_primitives_beyond_the_coordinate_limit_are_refused(make):
    with pytest.raises(InvalidPrimitiveError, match=r"within ±1000 m"):
        make()


def test_primitives_at_the_coordinate_limit_are_accepted_and_sample_within_it():
    from service.workspace import COORDINATE_LIMIT_M

    box = Box(center_m=(COORDINATE_LIMIT_M - 1.0, 0.0, 0.0), size_m=(1.0, 1.0, 1.0))
    points = box.sample_surface(500, np.random.default_rng(0))
    assert np.abs(points).max() <= COORDINATE_LIMIT_M


def test_every_primitive_is_registered_and_carries_all_its_forms():
    assert set(PRIMITIVE_CLASSES) == {type(p) for p in PRIMITIVES}  # a new primitive needs examples above
    assert {cls.type_name: cls for cls in PRIMITIVE_CLASSES} == PRIMITIVE_TYPES
    assert len({cls.kernel_kind for cls in PRIMITIVE_CLASSES}) == len(PRIMITIVE_CLASSES)
    for cls in PRIMITIVE_CLASSES:
        assert sorted(cls.API_FIELDS.values()) == sorted(f.name for f in dataclasses.fields(cls)), cls
        assert api_primitive_type(cls.api_key, cls.dim) is cls
        assert {"fcl_geometry", "kernel_row"} <= set(vars(cls)), cls  # its own, not the base's placeholders


@pytest.mark.parametrize("prim", PRIMITIVES, ids=IDS)
def test_the_api_form_round_trips_through_json(prim):
    api = json.loads(json.dumps(prim.to_api()))
    assert set(api) == set(type(prim).API_FIELDS)
    again = primitive_from_api(type(prim).api_key, api)
    assert again == prim and type(again) is type(prim)


def test_api_forms_by_name_and_dimension():
    assert primitive_from_api("spheres", {"center": [0.1, 0.2], "radius": 0.3}) == Circle((0.1, 0.2), 0.3)
    assert primitive_from_api("spheres", {"center": [0.1, 0.2, 0.0], "radius": 0.3}) == Sphere((0.1, 0.2, 0), 0.3)
    assert primitive_from_api("boxes", {"center": [0, 0, 0], "size": [1, 1, 1]}).yaw_rad == 0.0
    assert primitive_from_api("cylinders", {"center": [0, 0, 1], "radius": 0.2, "height": 0.5}) == Cylinder(
        (0, 0, 1), 0.2, 0.5)
    assert api_primitive_type("cylinders", 2) is None and api_primitive_type("cones", 3) is None
    with pytest.raises(InvalidPrimitiveError, match="cylinders have no 2-D form; expected a centre of 3 values"):
        primitive_from_api("cylinders", {"center": [0, 0], "radius": 0.2, "height": 0.5})
    with pytest.raises(InvalidPrimitiveError, match=r"Cylinder\.height_m must be > 0"):
        primitive_from_api("cylinders", {"center": [0, 0, 0], "radius": 0.2, "height": 0.0})


@pytest.mark.parametrize("prim", PRIMITIVES, ids=IDS)
def test_the_fcl_object_is_the_primitive(prim):
    """FCL's distance from small probe spheres to the primitive's object is its exact signed distance (outside),
    and FCL finds the probes inside it in collision: shape, size, yaw and centre all carried over."""
    obstacle = prim.fcl_object()
    probe_radius = 1e-3
    rng = np.random.default_rng(4)
    dim = prim.dim
    scale = 2.0 * prim.bounding_radius_m
    points = np.asarray(prim.center_m) + rng.uniform(-scale, scale, size=(200, dim))
    exact = prim.signed_distance(points)
    for point, expected in zip(points, exact, strict=True):
        centre = np.append(point, 0.0) if dim == 2 else point  # a circle's cylinder stands on z = 0
        probe = fcl.CollisionObject(fcl.Sphere(probe_radius), fcl.Transform(centre))
        if expected > 2 * probe_radius:
            gap = fcl.distance(obstacle, probe, fcl.DistanceRequest(), fcl.DistanceResult())
            assert gap == pytest.approx(expected - probe_radius, abs=1e-4), (point, expected)
        elif expected < -2 * probe_radius:
            assert fcl.collide(obstacle, probe, fcl.CollisionRequest(), fcl.CollisionResult())


def test_a_circle_is_a_cylinder_through_the_plane():
    rotation, translation = Circle((0.5, -0.6), 0.12).pose()
    np.testing.assert_array_equal(rotation, np.eye(3))
    np.testing.assert_array_equal(translation, [0.5, -0.6, 0.0])
    geometry = Circle((0.5, -0.6), 0.12).fcl_geometry()
    assert isinstance(geometry, fcl.Cylinder)
    assert (geometry.radius, geometry.lz) == (0.12, PLANAR_CIRCLE_HEIGHT_M)


@pytest.mark.parametrize("prim", PRIMITIVES, ids=IDS)
def test_kernel_rows_describe_the_primitive(prim):
    kind, size, yaw = prim.kernel_row()
    assert kind == type(prim).kernel_kind and len(size) == 3 and len(yaw) == 2
    assert math.isclose(math.hypot(*yaw), 1.0)
    np.testing.assert_array_equal(prim.pose()[1][:prim.dim], prim.center_m)
