"""The compiled sphere-pair loops equal the brute-force numpy gaps they replace."""

from __future__ import annotations

import numpy as np

from service.collision.sphere_kernels import smallest_point_segment_gaps, smallest_sphere_gaps
from service.robots.segments import segment_distances


def _random(seed: int):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-0.3, 0.3, (64, 30, 3))
    b = a + rng.uniform(-0.1, 0.1, (64, 30, 3))
    return a, b, rng.uniform(0.005, 0.08, 30)


def test_sphere_gaps_are_the_smallest_centre_distance_minus_radii() -> None:
    a, _, radii = _random(0)
    first, second = np.arange(0, 12), np.arange(12, 30)
    brute = (np.linalg.norm(a[:, first, None] - a[:, None, second], axis=-1)
             - radii[first][:, None] - radii[second][None, :]).reshape(len(a), -1).min(axis=1)
    assert np.allclose(smallest_sphere_gaps(a, radii, first, second), brute, atol=1e-12)
    assert (brute < 0).any() and (brute > 0).any()  # both touching and free rows are exercised


def test_point_segment_gaps_equal_the_segment_distances() -> None:
    a, b, radii = _random(1)
    points, segments = np.arange(0, 25), np.arange(25, 30)
    b[:, 27] = a[:, 27]  # a zero-length segment is a point
    brute = (segment_distances(a[:, points, None], a[:, points, None], a[:, None, segments], b[:, None, segments])
             - radii[points][:, None] - radii[segments][None, :]).reshape(len(a), -1).min(axis=1)
    assert np.allclose(smallest_point_segment_gaps(a, b, radii, points, segments), brute, atol=1e-12)
