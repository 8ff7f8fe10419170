"""Laws of the conservative sphere cover: it contains the solid convex hull, and its overshoot is as reported.

Measured, example-robot-data's Panda collision meshes, target 0.02 m, max_spheres 64 (CPU s on one shared core):

    mesh    spheres  overshoot  seconds      mesh    spheres  overshoot  seconds
    link0      47     19.7 mm    0.82        link5      14     19.9 mm    0.35
    link1      15     20.0 mm    0.29        link6      10     19.9 mm    0.23
    link2      18     20.0 mm    0.34        link7       8     18.1 mm    0.16
    link3      15     19.4 mm    0.31        hand        8     18.4 mm    0.12
    link4      13     19.8 mm    0.30        finger      2     11.6 mm    0.02
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np
import pytest
import trimesh

from service.robots.sphere_cover import (
    SphereCover,
    convex_hull_vertices,
    cover_contains,
    cover_convex_hull,
    cover_overshoot_m,
)


def _robots_dir() -> Path | None:
    try:
        share = importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")
    except importlib.metadata.PackageNotFoundError:
        return None
    return Path(str(share)) / "example-robot-data" / "robots"


ROBOTS = _robots_dir()
MESHES = {
    "panda_link3": "panda_description/meshes/collision/link3.stl",
    "panda_hand": "panda_description/meshes/collision/hand.stl",
    "ur5_forearm": "ur_description/meshes/ur5/collision/forearm.stl",
}
TARGET_M = 0.02
SAMPLING_TOLERANCE_M = 0.002
needs_meshes = pytest.mark.skipif(ROBOTS is None or not ROBOTS.is_dir(), reason="example-robot-data not installed")


@pytest.fixture(scope="module")
def covered() -> dict[str, tuple[trimesh.Trimesh, SphereCover]]:
    """Each mesh's convex hull (trimesh) and its cover at TARGET_M."""
    result = {}
    for name, path in MESHES.items():
        mesh = trimesh.load(ROBOTS / path, force="mesh")
        result[name] = (mesh.convex_hull, cover_convex_hull(mesh.vertices, TARGET_M))
    return result


def _inside_hull(hull: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(N,) bool: points (N, 3) below every face plane of a convex trimesh."""
    offsets = np.einsum("fk,fk->f", hull.face_normals, hull.triangles[:, 0])
    return (points @ hull.face_normals.T <= offsets + 1e-12).all(axis=1)


def _sample_solid(hull: trimesh.Trimesh, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) points uniform in the solid convex hull (rejection from its bounding box)."""
    found: list[np.ndarray] = []
    while sum(map(len, found)) < count:
        points = rng.uniform(hull.bounds[0], hull.bounds[1], size=(count, 3))
        found.append(points[_inside_hull(hull, points)])
    return np.vstack(found)[:count]


def _distance_to_hull(hull: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(N,) m from points to the solid convex hull: 0 inside, else to the nearest surface point (trimesh)."""
    distance = np.zeros(len(points))
    outside = ~_inside_hull(hull, points)
    distance[outside] = trimesh.proximity.closest_point(hull, points[outside])[1]
    return distance


def _fibonacci_directions(count: int) -> np.ndarray:
    """(count, 3) unit vectors spread evenly over the sphere."""
    z = 1.0 - (2.0 * np.arange(count) + 1.0) / count
    angle = np.pi * (3.0 - np.sqrt(5.0)) * np.arange(count)
    ring = np.sqrt(1.0 - z**2)
    return np.column_stack([ring * np.cos(angle), ring * np.sin(angle), z])


@needs_meshes
@pytest.mark.parametrize("name", list(MESHES))
def test_cover_contains_the_solid_hull(covered, name):
    hull, cover = covered[name]
    rng = np.random.default_rng(7)
    points = np.vstack([_sample_solid(hull, 100_000, rng), hull.vertices,
                        trimesh.sample.sample_surface(hull, 20_000, seed=7)[0]])
    assert cover_contains(cover.centres_m, cover.radii_m, points).all()
    assert not cover_contains(cover.centres_m, cover.radii_m - 0.001, points).all()  # tight: 1 mm less leaks


@needs_meshes
@pytest.mark.parametrize("name", list(MESHES))
def test_overshoot_is_within_target_and_matches_sampled_distances(covered, name):
    hull, cover = covered[name]
    assert len(cover.radii_m) < 64 and cover.overshoot_m <= TARGET_M
    assert cover_overshoot_m(cover.centres_m, cover.radii_m, hull.vertices) == pytest.approx(cover.overshoot_m)
    directions = _fibonacci_directions(500)
    on_spheres = (cover.centres_m[:, None, :] + cover.radii_m[:, None, None] * directions).reshape(-1, 3)
    sampled = _distance_to_hull(hull, on_spheres).max()
    assert cover.overshoot_m - SAMPLING_TOLERANCE_M <= sampled <= cover.overshoot_m + 1e-9
    directions = _fibonacci_directions(4000)
    support = (hull.vertices @ directions.T).max(axis=0)  # h(u), per direction
    estimate = (cover.centres_m @ directions.T + cover.radii_m[:, None] - support).max()
    assert cover.overshoot_m - SAMPLING_TOLERANCE_M <= estimate <= cover.overshoot_m + 1e-9


@pytest.mark.parametrize("shape", ["box", "point", "triangle", "collinear"])
def test_degenerate_and_simple_inputs_are_contained(shape):
    points = {"box": np.array(np.meshgrid([0, 0.3], [0, 0.1], [0, 0.05])).reshape(3, -1).T,
              "point": np.array([[0.1, -0.2, 0.3]]),
              "triangle": np.array([[0, 0, 0.1], [0.1, 0, 0.1], [0, 0.08, 0.1], [0.02, 0.02, 0.1]]),
              "collinear": np.outer([0, 0.1, 0.25, 0.4], [1, 2, 2]) / 3.0}[shape]
    cover = cover_convex_hull(points, TARGET_M)
    weights = np.random.default_rng(3).dirichlet(np.full(len(points), 0.3), size=20_000)
    assert cover_contains(cover.centres_m, cover.radii_m, np.vstack([points, weights @ points])).all()
    assert cover.overshoot_m <= TARGET_M
    assert cover.overshoot_m == pytest.approx(cover_overshoot_m(cover.centres_m, cover.radii_m, points))


@needs_meshes
def test_smaller_target_gives_more_spheres_and_less_overshoot():
    vertices = trimesh.load(ROBOTS / "panda_description/meshes/collision/link7.stl", force="mesh").vertices
    covers = [cover_convex_hull(vertices, target) for target in (0.04, 0.02, 0.01)]
    counts = [len(cover.radii_m) for cover in covers]
    overshoots = [cover.overshoot_m for cover in covers]
    assert counts == sorted(set(counts)) and overshoots == sorted(set(overshoots), reverse=True)
    assert all(o <= t for o, t in zip(overshoots, (0.04, 0.02, 0.01), strict=True))


def test_sphere_budget_is_kept():
    box = np.array(np.meshgrid([0, 0.5], [0, 0.4], [0, 0.3])).reshape(3, -1).T
    cover = cover_convex_hull(box, 0.001, max_spheres=5)
    assert len(cover.radii_m) == 5 and cover.overshoot_m > 0.001
    inner = np.random.default_rng(1).uniform(0, 1, size=(10_000, 3)) * [0.5, 0.4, 0.3]
    assert cover_contains(cover.centres_m, cover.radii_m, np.vstack([box, inner])).all()


def test_overshoot_of_an_edited_cover_is_exact():
    cube = np.array(np.meshgrid([0, 1], [0, 1], [0, 1])).reshape(3, -1).T
    assert cover_overshoot_m([[0.5, 0.5, 0.5]], [1.0], cube) == pytest.approx(0.5)  # inside: r − depth
    assert cover_overshoot_m([[2.0, 0.5, 0.5]], [3.0], cube) == pytest.approx(4.0)  # outside a face: r + 1
    assert cover_overshoot_m([[2.0, 2.0, 2.0]], [3.0], cube) == pytest.approx(3.0 + np.sqrt(3.0))  # a corner
    assert cover_overshoot_m([[0.5, 0.5, 0.5], [0.5, 0.5, 0.9]], [0.2, 0.3], cube) == pytest.approx(0.2)


def test_cover_contains_closed_balls_in_blocks():
    centres, radii = np.array([[0.0, 0, 0], [1.0, 0, 0]]), np.array([0.5, 0.25])
    points = np.repeat([[0.5, 0, 0], [1.25, 0, 0], [0.75, 0.01, 0], [1.0, 0.3, 0]], 150_000, axis=0)  # 2 blocks
    inside = cover_contains(centres, radii, points)
    assert inside[:300_000].all() and not inside[300_000:].any()


@needs_meshes
def test_convex_hull_vertices_are_the_hull_with_outward_faces():
    mesh = trimesh.load(ROBOTS / MESHES["panda_link3"], force="mesh")
    vertices, faces = convex_hull_vertices(mesh.vertices)
    rebuilt = trimesh.Trimesh(vertices, faces, process=False)
    assert rebuilt.is_watertight and rebuilt.volume == pytest.approx(mesh.convex_hull.volume, rel=1e-9)
    assert convex_hull_vertices(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, 0]]))[1].shape == (1, 3)
    assert [len(convex_hull_vertices(np.outer(range(n), [1, 1, 0]))[0]) for n in (1, 3)] == [1, 2]
