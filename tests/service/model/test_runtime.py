"""C2GRuntime: point preparation laws (determinism, order independence, exact padding), the cost and its analytic
gradient against a direct numpy transcription of service.model.config, and clear errors on bad input."""

import numpy as np
import pytest

from service.errors import C2GError, InvalidConfigurationError, InvalidPointCloudError
from service.model.errors import ModelLoadError, WeightsMismatchError
from service.model.features import configuration_features, feature_jacobian
from service.model.manifest import HEAD_FILE, load_manifest, write_manifest
from service.model.runtime import C2GRuntime, GeneratedWeights, _FeatureMap, lexicographic_order


@pytest.fixture
def gen3(gen3_model_dir):
    return C2GRuntime.load(gen3_model_dir)


@pytest.fixture
def planar2(planar2_model_dir):
    return C2GRuntime.load(planar2_model_dir)


def reference_cost(runtime, weights, q, g):
    """f(q, g) straight from the formulas in service.model.config, float64, broadcasting over (B, K, D)."""
    config, head = runtime.config, runtime.head
    g = np.broadcast_to(g, q.shape)
    x = np.concatenate([configuration_features(config, q), configuration_features(config, g)], axis=1)
    a = np.exp(-0.5 * (((x[:, None, :] - weights.centres[None]) * weights.inverse_widths[None]) ** 2).sum(axis=2))
    f64 = {name: np.asarray(getattr(head, name), dtype=np.float64) for name in ("W1", "b1", "W2", "b2", "w3")}
    h1 = np.maximum(a @ f64["W1"] + f64["b1"], 0)
    h2 = np.maximum(h1 @ f64["W2"] + f64["b2"], 0)
    return head.cost_scale * np.logaddexp(0, h2 @ f64["w3"] + head.b3)


def random_queries(runtime, rng, batch):
    config = runtime.config
    lower, upper = np.array(config.lower_rad), np.array(config.upper_rad)
    q = rng.uniform(lower, upper, (batch, config.dof))
    g = rng.uniform(lower, upper, config.dof)
    return q, g


def random_cloud(rng, count, dim=3):
    return rng.uniform(-0.8, 0.8, (count, dim))


def test_prepared_points_are_deterministic_sorted_and_a_subset(gen3):
    cloud = random_cloud(np.random.default_rng(1), 500)
    prepared = gen3.prepare_points(cloud)
    assert prepared.shape == (64, 3) and prepared.dtype == np.float32
    np.testing.assert_array_equal(prepared, gen3.prepare_points(cloud))
    np.testing.assert_array_equal(prepared, prepared[np.lexsort(prepared.T[::-1])])
    rows = {tuple(r) for r in cloud.astype(np.float32)}
    assert all(tuple(r) in rows for r in prepared)
    assert len({tuple(r) for r in prepared}) == 64  # evenly spaced picks, no repeats
    sorted_cloud = cloud.astype(np.float32)[np.lexsort(cloud.astype(np.float32).T[::-1])]
    np.testing.assert_array_equal(prepared[[0, -1]], sorted_cloud[[0, -1]])  # keeps both ends


def test_weights_do_not_depend_on_point_order(gen3):
    rng = np.random.default_rng(2)
    for count in (7, 64, 500):
        cloud = random_cloud(rng, count)
        cloud[1::3, 0] = cloud[0, 0]  # many ties in x, resolved by y then z
        shuffled = cloud[rng.permutation(count)]
        np.testing.assert_array_equal(gen3.prepare_points(cloud), gen3.prepare_points(shuffled))
        first, second = gen3.encode(cloud), gen3.encode(shuffled)
        np.testing.assert_array_equal(first.centres, second.centres)
        np.testing.assert_array_equal(first.inverse_widths, second.inverse_widths)


def test_lexicographic_order_matches_lexsort_with_ties():
    rng = np.random.default_rng(3)
    grid = rng.integers(-2, 3, (400, 3)).astype(np.float32) * np.float32(0.25)  # heavy ties in every column
    for cloud in (grid, grid[:, :2], rng.normal(size=(300, 3)).astype(np.float32)):
        np.testing.assert_array_equal(cloud[lexicographic_order(cloud)], cloud[np.lexsort(cloud.T[::-1])])


def test_small_clouds_pad_cyclically_and_exactly(gen3):
    cloud = random_cloud(np.random.default_rng(4), 10)
    prepared = gen3.prepare_points(cloud)
    assert prepared.shape == (64, 3)
    np.testing.assert_array_equal(prepared, np.tile(prepared[:10], (7, 1))[:64])
    unpadded = cloud.astype(np.float32)[None]
    centres, inverse_widths = gen3.session.run(["centres", "inverse_widths"], {"points": unpadded})
    weights = gen3.encode(cloud)
    np.testing.assert_allclose(weights.centres, centres[0], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(weights.inverse_widths, inverse_widths[0], rtol=1e-6, atol=1e-7)
    assert gen3.prepare_points(cloud[:1]).shape == (64, 3)


def test_planar_clouds_accept_z_and_drop_it(planar2):
    cloud = random_cloud(np.random.default_rng(5), 100)
    np.testing.assert_array_equal(planar2.prepare_points(cloud), planar2.prepare_points(cloud[:, :2]))
    assert planar2.encode(cloud).centres.shape == (12, 8)


def test_generated_weights_are_float64_read_only(gen3):
    weights = gen3.encode(random_cloud(np.random.default_rng(6), 80))
    assert weights.centres.dtype == np.float64 and weights.centres.shape == (12, 22)
    assert (weights.inverse_widths > 0).all() and weights.kernels == 12
    with pytest.raises(ValueError, match="read-only"):
        weights.centres[0, 0] = 1.0


@pytest.mark.parametrize("robot", ["gen3", "planar2"])
def test_feature_map_matches_service_model_features(robot, request):
    runtime = request.getfixturevalue(robot)
    q, _ = random_queries(runtime, np.random.default_rng(7), 50)
    q[:3] = np.array(runtime.config.upper_rad)  # the ±π ends of continuous joints too
    mapping = _FeatureMap(runtime.config)
    phi, angles = mapping.features(q)
    np.testing.assert_allclose(phi, configuration_features(runtime.config, q), rtol=0, atol=1e-14)
    d_features = np.random.default_rng(8).normal(size=phi.shape)
    expected = np.einsum("bf,bfj->bj", d_features, feature_jacobian(runtime.config, q))
    np.testing.assert_allclose(mapping.pullback(d_features, angles), expected, rtol=0, atol=1e-13)


@pytest.mark.parametrize("robot", ["gen3", "planar2"])
def test_cost_matches_the_formula_and_gradient_matches_finite_differences(robot, request):
    runtime = request.getfixturevalue(robot)
    rng = np.random.default_rng(9)
    weights = runtime.encode(random_cloud(rng, 200, runtime.config.point_dim))
    q, g = random_queries(runtime, rng, 40)
    cost, grad = runtime.cost_and_gradient(weights, q, g)
    assert cost.shape == (40,) and grad.shape == (40, runtime.config.dof)
    assert (cost >= 0).all() and np.ptp(cost) > 1e-3  # a non-trivial function
    np.testing.assert_allclose(cost, reference_cost(runtime, weights, q, g), rtol=1e-5, atol=1e-7)
    np.testing.assert_array_equal(runtime.cost(weights, q, g), cost)
    step = 1e-5
    numeric = np.stack([(reference_cost(runtime, weights, q + step * e, g)
                         - reference_cost(runtime, weights, q - step * e, g)) / (2 * step)
                        for e in np.eye(runtime.config.dof)], axis=1)
    np.testing.assert_allclose(grad, numeric, rtol=1e-4, atol=1e-5 * np.abs(numeric).max())


def test_shared_goal_equals_per_row_goals_and_batch_of_one(gen3):
    rng = np.random.default_rng(10)
    weights = gen3.encode(random_cloud(rng, 90))
    q, g = random_queries(gen3, rng, 16)
    shared = gen3.cost_and_gradient(weights, q, g)
    per_row = gen3.cost_and_gradient(weights, q, np.tile(g, (16, 1)))
    np.testing.assert_allclose(shared[0], per_row[0], rtol=1e-12)
    np.testing.assert_allclose(shared[1], per_row[1], rtol=1e-10, atol=1e-12)
    single = gen3.cost_and_gradient(weights, q[3:4], g)
    np.testing.assert_allclose(single[0], shared[0][3:4], rtol=1e-6)
    np.testing.assert_allclose(single[1], shared[1][3:4], rtol=1e-5, atol=1e-8)


def test_cost_is_periodic_in_continuous_joints(gen3):
    rng = np.random.default_rng(11)
    weights = gen3.encode(random_cloud(rng, 90))
    q, g = random_queries(gen3, rng, 8)
    continuous = np.flatnonzero(gen3.config.continuous)
    q[:, continuous] = np.pi - 1e-9
    wrapped = q.copy()
    wrapped[:, continuous] = -np.pi + 1e-9
    shifted = q.copy()
    shifted[:, continuous] -= 2 * np.pi
    for other in (wrapped, shifted):
        for a, b in zip(gen3.cost_and_gradient(weights, q, g), gen3.cost_and_gradient(weights, other, g),
                        strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize(("points", "message"), [
    (np.full((5, 3), np.nan), "finite"),
    (np.array([[0.0, 0.0, np.inf]]), "finite"),
    (np.array([[1e39, 0.0, 0.0]]), "finite"),  # beyond float32
    (np.zeros((0, 3)), "empty"),
    ([], "empty"),
    (np.zeros(3), r"\(N, 3\)"),
    (np.zeros((4, 2)), r"\(N, 3\)"),
    (np.zeros((4, 3, 1)), r"\(N, 3\)"),
    ([["a", "b", "c"]], "numeric"),
])
def test_bad_clouds_raise_clear_errors(gen3, points, message):
    with pytest.raises(InvalidPointCloudError, match=message):
        gen3.encode(points)


def test_planar_cloud_errors_list_both_accepted_shapes(planar2):
    with pytest.raises(InvalidPointCloudError, match=r"\(N, 2\) or \(N, 3\)"):
        planar2.encode(np.zeros((4, 4)))


@pytest.mark.parametrize(("q", "g", "message"), [
    (np.zeros((4, 6)), np.zeros(7), r"q must have shape \(B, 7\)"),
    (np.zeros(7), np.zeros(7), r"q must have shape \(B, 7\)"),
    (np.zeros((0, 7)), np.zeros(7), r"B >= 1"),
    (np.zeros((4, 7)), np.zeros(6), r"g must have shape \(7,\) or \(B, 7\)"),
    (np.zeros((4, 7)), np.zeros((5, 7)), r"g must have shape"),
    (np.full((4, 7), np.nan), np.zeros(7), "q must be finite"),
    (np.zeros((4, 7)), np.full(7, np.inf), "g must be finite"),
    ([["x"] * 7], np.zeros(7), "numbers"),
])
def test_bad_queries_raise_clear_errors(gen3, q, g, message):
    weights = gen3.encode(random_cloud(np.random.default_rng(12), 20))
    with pytest.raises(InvalidConfigurationError, match=message):
        gen3.cost_and_gradient(weights, q, g)
    with pytest.raises(InvalidConfigurationError, match=message):
        gen3.cost(weights, q, g)


def test_weights_of_another_model_are_rejected(gen3, planar2):
    weights = planar2.encode(random_cloud(np.random.default_rng(13), 20, 2))
    with pytest.raises(WeightsMismatchError, match=r"expected \(12, 22\)"):
        gen3.cost(weights, np.zeros((2, 7)), np.zeros(7))
    with pytest.raises(WeightsMismatchError, match="input_dim"):
        GeneratedWeights(np.zeros((3, 4)), np.zeros((3, 5)))
    assert issubclass(WeightsMismatchError, C2GError)


def test_head_with_wrong_shapes_is_rejected_at_load(gen3_model_dir):
    config = load_manifest(gen3_model_dir).config
    with np.load(gen3_model_dir / HEAD_FILE) as archive:
        arrays = dict(archive)
    arrays["W2"] = arrays["W2"][:, :5]
    np.savez(gen3_model_dir / HEAD_FILE, **arrays)
    write_manifest(gen3_model_dir, config, training={}, held_out_metrics={}, package_versions={})
    with pytest.raises(ModelLoadError, match=r"head.npz: W2 has shape \(16, 5\); expected \(16, 8\)"):
        C2GRuntime.load(gen3_model_dir)
    arrays["W2"] = np.zeros((16, 8), dtype=np.float32)
    del arrays["b3"]
    np.savez(gen3_model_dir / HEAD_FILE, **arrays)
    write_manifest(gen3_model_dir, config, training={}, held_out_metrics={}, package_versions={})
    with pytest.raises(ModelLoadError, match="missing array 'b3'"):
        C2GRuntime.load(gen3_model_dir)


def test_clouds_that_overflow_the_encoder_are_rejected(gen3):
    cloud = random_cloud(np.random.default_rng(14), 20)
    cloud[3] = 3e38  # finite in float32, inf after scaling by 1 / point_scale_m
    with pytest.raises(InvalidPointCloudError, match="non-finite weights"):
        gen3.encode(cloud)


@pytest.mark.parametrize("shared_goal", [True, False])
def test_cost_in_chunks_equals_one_pass(gen3, shared_goal):
    """Beyond COST_CHUNK rows the cost is evaluated in chunks (bounded memory) with the same values, to float32
    rounding: BLAS may block a float32 product of another row count differently (seen on AMD EPYC's OpenBLAS)."""
    from service.model.runtime import COST_CHUNK

    rng = np.random.default_rng(12)
    weights = gen3.encode(random_cloud(rng, 90))
    rows = COST_CHUNK * 2 + 17
    q, g = random_queries(gen3, rng, rows)
    if not shared_goal:
        g = random_queries(gen3, rng, rows)[0]
    one_pass = gen3._evaluate(weights, q, g, gradient=False)[0]
    np.testing.assert_allclose(gen3.cost(weights, q, g), one_pass, rtol=1e-6)
