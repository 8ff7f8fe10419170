"""Laws of the vectorised segment-segment distance."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from service.robots.segments import segment_distances

coords = arrays(np.float64, (4, 3), elements=st.floats(-1.0, 1.0, allow_nan=False))


def _brute_force(p1, q1, p2, q2, samples=401):
    t = np.linspace(0.0, 1.0, samples)[:, None]
    first = p1 + (q1 - p1) * t
    second = p2 + (q2 - p2) * t
    return np.linalg.norm(first[:, None] - second[None], axis=-1).min()


@settings(max_examples=200, deadline=None)
@given(coords)
def test_never_more_than_dense_sampling_and_close_to_it(points):
    p1, q1, p2, q2 = points
    exact = segment_distances(p1, q1, p2, q2)
    sampled = _brute_force(p1, q1, p2, q2)
    # the exact minimum is below any sampled pair, and sampling at 1/400 of the length gets close
    assert exact <= sampled + 1e-9
    longest = max(np.linalg.norm(q1 - p1), np.linalg.norm(q2 - p2))
    assert sampled - exact <= longest / 400 + 1e-9


@settings(max_examples=100, deadline=None)
@given(coords)
def test_symmetric_in_segments_and_in_end_order(points):
    p1, q1, p2, q2 = points
    d = segment_distances(p1, q1, p2, q2)
    # floating-point round-off only
    np.testing.assert_allclose(segment_distances(p2, q2, p1, q1), d, atol=1e-8)
    np.testing.assert_allclose(segment_distances(q1, p1, q2, p2), d, atol=1e-8)


def test_degenerate_segments_are_points():
    a = np.array([0.0, 0.0, 0.0])
    b = np.array([1.0, 0.0, 0.0])
    point = np.array([0.5, 2.0, 0.0])
    assert np.isclose(segment_distances(point, point, a, b), 2.0)
    assert np.isclose(segment_distances(a, b, point, point), 2.0)
    assert np.isclose(segment_distances(a, a, point, point), np.linalg.norm(point))


def test_parallel_and_crossing_cases():
    a, b = np.array([0.0, 0, 0]), np.array([1.0, 0, 0])
    assert np.isclose(segment_distances(a, b, a + [0, 0.3, 0], b + [0, 0.3, 0]), 0.3)
    assert np.isclose(segment_distances(a, b, np.array([0.5, -1, 0.2]), np.array([0.5, 1, 0.2])), 0.2)
    assert np.isclose(segment_distances(a, b, np.array([2.0, 0, 0]), np.array([3.0, 0, 0])), 1.0)


def test_batched_equals_one_by_one():
    rng = np.random.default_rng(0)
    p1, q1, p2, q2 = rng.normal(size=(4, 50, 3))
    batched = segment_distances(p1, q1, p2, q2)
    single = [segment_distances(p1[i], q1[i], p2[i], q2[i]) for i in range(50)]
    np.testing.assert_allclose(batched, single)
