"""Laws of `Workspace`: validation, read-only storage, sampling from primitives, fingerprint, round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from service.errors import InvalidPointCloudError, InvalidPrimitiveError, InvalidWorkspaceError
from service.workspace import (
    MAX_POINTS,
    Box,
    Circle,
    Cylinder,
    Sphere,
    Workspace,
    signed_distance_to_primitives,
)
from service.workspace.workspace import _allocate

BOXES = (
    Box((0.5, 0.0, 0.1), (0.2, 0.2, 0.2)),
    Box((-0.4, 0.3, 0.15), (0.1, 0.4, 0.3), yaw_rad=0.3),
)
SHAPES_3D = (*BOXES, Sphere((0.0, 0.6, 0.3), 0.1), Cylinder((0.0, -0.6, 0.2), 0.08, 0.4))


def _grid_cloud(n: int, seed: int = 0) -> np.ndarray:
    """Points on the integer-micrometre grid, so tiny jitter cannot cross a quantisation boundary."""
    return np.random.default_rng(seed).integers(-500_000, 500_000, size=(n, 3)) * 1e-6


def test_from_points_stores_a_read_only_contiguous_float64_copy():
    src = np.asfortranarray(np.arange(12, dtype=np.float32).reshape(4, 3))
    ws = Workspace.from_points(src)
    assert ws.points_m.dtype == np.float64 and ws.points_m.flags.c_contiguous
    assert not ws.points_m.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        ws.points_m[0, 0] = 1.0
    src[0, 0] = 99.0
    assert ws.points_m[0, 0] == 0.0
    assert ws.n_points == 4 and ws.dim == 3 and ws.primitives == ()
    assert Workspace.from_points([[0, 0, 0], [1, 2, 3]]).points_m.tolist() == [[0, 0, 0], [1, 2, 3]]


def test_planar_workspace_accepts_xy_or_drops_z():
    xy = Workspace.from_points([[0.1, 0.2], [0.3, 0.4]], dim=2)
    xyz = Workspace.from_points([[0.1, 0.2, 5.0], [0.3, 0.4, -1.0]], dim=2)
    assert xy.points_m.shape == (2, 2) and xyz.points_m.flags.c_contiguous
    np.testing.assert_array_equal(xy.points_m, xyz.points_m)
    assert xy.fingerprint == xyz.fingerprint


@pytest.mark.parametrize(
    ("points", "dim", "match"),
    [
        (np.zeros((5, 4)), 3, r"points must have shape \(N, 3\) for dim=3; got \(5, 4\)"),
        (np.zeros((5, 2)), 3, r"shape \(N, 3\) for dim=3; got \(5, 2\)"),
        (np.zeros(3), 3, r"shape \(N, 3\) for dim=3; got \(3,\)"),
        (np.zeros((2, 2, 3)), 3, r"got \(2, 2, 3\)"),
        (np.zeros((5, 4)), 2, r"shape \(N, 2\) or \(N, 3\) for dim=2; got \(5, 4\)"),
        ([], 3, "point cloud is empty; expected at least 1 point"),
        (np.zeros((0, 3)), 3, "point cloud is empty; expected at least 1 point"),
        ([[0, 0, 0], [1, 2]], 3, r"numeric array of shape \(N, 3\)"),
        ([["a", "b", "c"]], 3, r"numeric array of shape \(N, 3\)"),
    ],
)
def test_bad_point_clouds_raise_with_what_was_expected(points, dim, match):
    with pytest.raises(InvalidPointCloudError, match=match):
        Workspace.from_points(points, dim=dim)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_points_report_count_and_first_row(bad):
    pts = np.zeros((10, 3))
    pts[3, 1] = bad
    pts[7, 0] = bad
    pts[7, 2] = bad
    expected = r"finite; 2 of 10 rows contain NaN or inf \(first bad row index 3\)"
    with pytest.raises(InvalidPointCloudError, match=expected):
        Workspace.from_points(pts)


def test_non_finite_z_is_ignored_when_dropped_for_planar():
    ws = Workspace.from_points([[0.0, 1.0, np.nan]], dim=2)
    assert ws.points_m.tolist() == [[0.0, 1.0]]


def test_too_many_points_names_the_limit():
    assert MAX_POINTS == 200_000
    Workspace.from_points(np.zeros((MAX_POINTS, 3)))
    expected = f"{MAX_POINTS + 1} points; expected at most MAX_POINTS = 200000"
    with pytest.raises(InvalidPointCloudError, match=expected):
        Workspace.from_points(np.zeros((MAX_POINTS + 1, 3)))


@pytest.mark.parametrize("dim", [1, 4, True, "3"])
def test_bad_dim(dim):
    with pytest.raises(InvalidWorkspaceError, match="dim must be 2 or 3"):
        Workspace.from_points(np.zeros((2, 3)), dim=dim)


def test_direct_construction_validates_too():
    with pytest.raises(InvalidPointCloudError, match="empty"):
        Workspace(points_m=np.zeros((0, 3)))
    with pytest.raises(InvalidWorkspaceError, match="2-D; expected 3-D primitives"):
        Workspace(points_m=np.zeros((1, 3)), primitives=(Circle((0, 0), 1),), dim=3)
    with pytest.raises(InvalidPrimitiveError, match="must be one of Box, Sphere, Cylinder, Circle"):
        Workspace(points_m=np.zeros((1, 3)), primitives=("box",))


def test_from_primitives_samples_exactly_n_points_on_the_surfaces():
    ws = Workspace.from_primitives(SHAPES_3D, n_points=1001, seed=3)
    assert ws.n_points == 1001 and ws.dim == 3 and ws.primitives == SHAPES_3D
    assert np.max(np.abs(signed_distance_to_primitives(SHAPES_3D, ws.points_m))) < 1e-9
    # Each primitive's share follows its surface area (within one point of the largest-remainder quota).
    owner = np.argmin(np.abs(np.stack([p.signed_distance(ws.points_m) for p in SHAPES_3D])), axis=0)
    counts = np.bincount(owner, minlength=len(SHAPES_3D))
    areas = np.array([p.surface_area_m2() for p in SHAPES_3D])
    assert np.all(np.abs(counts - (1 + (1001 - 4) * areas / areas.sum())) < 1.0)


def test_from_primitives_gives_every_primitive_a_point():
    tiny = Sphere((0.0, 0.0, 0.0), 1e-3)
    huge = Box((2.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    ws = Workspace.from_primitives([huge, tiny], n_points=10)
    assert ws.n_points == 10
    assert np.sum(np.abs(tiny.signed_distance(ws.points_m)) < 1e-9) == 1
    planar = Workspace.from_primitives([Circle((0, 0), 1), Circle((3, 0), 0.1)], n_points=2)
    assert planar.dim == 2 and planar.points_m.shape == (2, 2)


def test_from_primitives_is_deterministic_in_the_seed():
    a = Workspace.from_primitives(SHAPES_3D, n_points=256, seed=5)
    b = Workspace.from_primitives(SHAPES_3D, n_points=256, seed=5)
    c = Workspace.from_primitives(SHAPES_3D, n_points=256, seed=6)
    np.testing.assert_array_equal(a.points_m, b.points_m)
    assert a.fingerprint == b.fingerprint != c.fingerprint


def test_from_primitives_errors():
    with pytest.raises(InvalidWorkspaceError, match=r"same dim.*Circle is 2-D.*got a mix of dims \[2, 3\]"):
        Workspace.from_primitives([Circle((0, 0), 0.1), BOXES[0]])
    with pytest.raises(InvalidWorkspaceError, match="at least 1 primitive"):
        Workspace.from_primitives([])
    with pytest.raises(InvalidWorkspaceError, match=r"between the number of primitives \(4\) and MAX_POINTS"):
        Workspace.from_primitives(SHAPES_3D, n_points=3)
    with pytest.raises(InvalidWorkspaceError, match="MAX_POINTS = 200000; got 200001"):
        Workspace.from_primitives(SHAPES_3D, n_points=MAX_POINTS + 1)
    with pytest.raises(InvalidWorkspaceError, match="seed must be a non-negative integer"):
        Workspace.from_primitives(SHAPES_3D, seed=-1)
    with pytest.raises(InvalidPrimitiveError, match="primitives\\[0\\] must be one of"):
        Workspace.from_primitives([{"type": "box"}])


@settings(max_examples=200, deadline=None)
@given(
    areas=st.lists(st.floats(1e-9, 1e3), min_size=1, max_size=20),
    extra=st.integers(0, 5000),
)
def test_allocation_is_exact_positive_and_proportional(areas, extra):
    n = len(areas) + extra
    counts = np.array(_allocate(areas, n))
    a = np.asarray(areas)
    assert counts.sum() == n and np.all(counts >= 1)
    assert np.all(np.abs(counts - 1 - extra * a / a.sum()) < 1.0)


def test_fingerprint_ignores_row_and_primitive_order_and_is_cached():
    ws = Workspace.from_primitives(SHAPES_3D, n_points=300, seed=1)
    perm = np.random.default_rng(0).permutation(ws.n_points)
    shuffled = Workspace(points_m=ws.points_m[perm], primitives=SHAPES_3D[::-1], dim=3)
    assert shuffled.fingerprint == ws.fingerprint
    assert len(ws.fingerprint) == 64 and int(ws.fingerprint, 16) >= 0
    assert ws.fingerprint is ws.fingerprint


def test_fingerprint_resolution_is_one_micrometre():
    pts = _grid_cloud(200)
    base = Workspace.from_points(pts).fingerprint
    assert Workspace.from_points(pts + 1e-9).fingerprint == base  # sub-µm jitter is quantised away
    for axis in range(3):
        moved = pts.copy()
        moved[17, axis] += 1e-3
        assert Workspace.from_points(moved).fingerprint != base
    moved = pts.copy()
    moved[5, 0] += 1e-6
    assert Workspace.from_points(moved).fingerprint != base


def test_fingerprint_depends_on_primitives_and_dim():
    pts = np.array([[0.0, 0.0, 0.0], [0.1, 0.2, 0.0]])
    bare = Workspace.from_points(pts)
    with_box = Workspace(points_m=pts, primitives=BOXES[:1], dim=3)
    assert bare.fingerprint != with_box.fingerprint
    assert Workspace.from_points(pts[:, :2], dim=2).fingerprint != Workspace.from_points(pts).fingerprint
    assert Workspace.from_points(pts).fingerprint != Workspace.from_points(np.vstack([pts, pts])).fingerprint


@pytest.mark.parametrize("dim", [2, 3])
def test_dict_round_trip_through_json(dim):
    prims = (Circle((0.3, 0.4), 0.1), Circle((-0.5, 0.2), 0.2)) if dim == 2 else SHAPES_3D
    ws = Workspace.from_primitives(prims, n_points=128, seed=11)
    again = Workspace.from_dict(json.loads(json.dumps(ws.to_dict())))
    np.testing.assert_array_equal(again.points_m, ws.points_m)
    assert again.primitives == ws.primitives and again.dim == dim
    assert again.fingerprint == ws.fingerprint
    cloud = Workspace.from_dict({"points_m": [[0, 0, 0]]})
    assert cloud.dim == 3 and cloud.primitives == ()


def test_from_dict_errors():
    with pytest.raises(InvalidWorkspaceError, match="needs a 'points_m' key"):
        Workspace.from_dict({"dim": 3})
    with pytest.raises(InvalidWorkspaceError, match="'primitives' must be a list"):
        Workspace.from_dict({"points_m": [[0, 0, 0]], "primitives": "box"})
    with pytest.raises(InvalidPrimitiveError, match="unknown primitive type"):
        Workspace.from_dict({"points_m": [[0, 0, 0]], "primitives": [{"type": "torus"}]})


def test_workspace_is_frozen_and_compared_by_identity():
    ws = Workspace.from_points([[0, 0, 0]])
    with pytest.raises(AttributeError):
        ws.dim = 2
    assert ws != Workspace.from_points([[0, 0, 0]])
    assert "n_points=1" in repr(ws)


@pytest.mark.parametrize("far", [1e200, -1000.001, 1e4])
def test_points_beyond_the_coordinate_limit_are_refused(far):
    """A point at 1e200 m used to kill the process in FCL's tree set-up; now it is refused with the limit."""
    with pytest.raises(InvalidPointCloudError, match=r"within ±1000 m .* 1 of 2 rows do not \(first: row 0"):
        Workspace.from_points([[far, 0.0, 0.0], [0.5, 0.0, 0.0]])
    assert Workspace.from_points([[1000.0, -1000.0, 0.0]]).n_points == 1
