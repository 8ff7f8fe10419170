"""export_run: torch C2GNet -> encoder.onnx + head.npz + manifest.json, and the serving runtime reproduces torch
(encoder outputs, costs, ∂f/∂q by autograd) within 1e-4 relative, for planar2 and gen3."""

import json
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")

from service.model.manifest import ENCODER_FILE, HEAD_FILE, MANIFEST_NAME, file_sha256, load_manifest  # noqa: E402
from service.model.runtime import C2GRuntime  # noqa: E402
from service.robots import SHIPPED_MODEL_STORE, load_robot  # noqa: E402
from training.dataset.spec import DatasetSpec  # noqa: E402
from training.export import ExportError, export_run  # noqa: E402
from training.model.checkpoint import save_checkpoint  # noqa: E402
from training.model.network import C2GNet, model_config_for  # noqa: E402

torch.set_num_threads(1)
RTOL = 1e-4


def random_network(robot: str, seed: int) -> C2GNet:
    """A C2GNet whose cost varies with q, g and the cloud: kernels ~0.4 wide (so they overlap in every
    dimension), a larger cloud influence and a random head. Default sizes (gen3: 128 kernels)."""
    torch.manual_seed(seed)
    network = C2GNet(model_config_for(robot))
    encoder, head, k, d = network.encoder, network.head, network.config.kernels, network.config.input_dim
    with torch.no_grad():
        encoder.parameters_out.weight.mul_(3.0)
        widths = math.log(math.expm1(0.4 if robot == "gen3" else 0.8)) + 0.3 * torch.randn(k * d)
        encoder.parameters_out.bias[k * d:] = widths
        for layer in (head.hidden1, head.hidden2, head.output):
            layer.weight.normal_(0.0, 1.0 / math.sqrt(layer.in_features) * 2)
            layer.bias.normal_(0.0, 0.1)
        head.cost_scale.fill_(2.5)
    return network.eval()


def write_run(run_dir, network: C2GNet) -> None:
    """A run directory the way training.fit writes one (checkpoint, metrics.json, split.json)."""
    run_dir.mkdir(parents=True)
    config = network.config
    spec = DatasetSpec.create(config.robot, 6, 3, seed=4)
    save_checkpoint(run_dir, {"step": 7, "epoch": 1, "model_state": network.state_dict(), "optimizer_state": {},
                              "model_config": config.to_dict(), "dataset_spec": spec.to_json(),
                              "options": {"seed": 0, "lr": 3e-4}, "training_seconds": 1.5,
                              "init_from": "/elsewhere/base-run"})  # absolute, as runs before the rule wrote it
    (run_dir / "metrics.json").write_text(json.dumps({"steps": 7, "heldout_rmse_rad": 0.25,
                                                      "heldout_relative_rmse": 0.1, "train_workspaces": 5,
                                                      "init_from": "/elsewhere/base-run"}))
    (run_dir / "split.json").write_text(json.dumps({"seed": 0, "heldout_positions": [2],
                                                    "heldout_workspace_indices": [2], "heldout_scene_seeds": [99],
                                                    "train_positions": [0, 1, 3, 4, 5]}))


@pytest.fixture(scope="module", params=["planar2", "gen3"])
def exported(request, tmp_path_factory):
    robot = request.param
    root = tmp_path_factory.mktemp(f"export-{robot}")
    network = random_network(robot, seed=1)
    write_run(root / "run", network)
    manifest_path = export_run(root / "run", root / "model")
    return network, manifest_path, C2GRuntime.load(root / "model")


def cloud(rng, count, dim):
    return rng.uniform(-0.9, 0.9, (count, dim))


def queries(config, rng, batch):
    """q (batch, dof) and g (dof,) within the limits; rows 0-3 put every continuous joint at or near ±π."""
    lower, upper = np.array(config.lower_rad), np.array(config.upper_rad)
    q = rng.uniform(lower, upper, (batch, config.dof))
    continuous = np.flatnonzero(config.continuous)
    for row, value in enumerate((np.pi, -np.pi, np.pi - 1e-6, -np.pi + 1e-6)):
        q[row, continuous] = value
    return q, rng.uniform(lower, upper, config.dof)


def torch_cost_and_gradient(network, points, q, g, dtype=torch.float32):
    """Torch forward of the whole network and ∂f/∂q by autograd -> (B,), (B, dof) numpy."""
    model = network if dtype == torch.float32 else C2GNet(network.config).to(dtype).eval()
    if dtype != torch.float32:
        model.load_state_dict(network.state_dict())
    q_t = torch.tensor(q, dtype=dtype)[None].requires_grad_(True)
    g_t = torch.tensor(np.broadcast_to(g, q.shape), dtype=dtype)[None]
    cost = model(torch.tensor(points, dtype=dtype)[None], q_t, g_t)
    (grad,) = torch.autograd.grad(cost.sum(), q_t)
    return cost[0].detach().numpy().astype(np.float64), grad[0].numpy().astype(np.float64)


def test_export_writes_checked_onnx_head_and_manifest(exported):
    network, manifest_path, _ = exported
    model_dir, config = manifest_path.parent, network.config
    assert manifest_path.name == MANIFEST_NAME
    # the model and the robot's definition: a complete robot folder of a model store
    assert sorted(p.name for p in model_dir.iterdir()) == sorted([ENCODER_FILE, HEAD_FILE, MANIFEST_NAME,
                                                                  "robot.json", "robot.urdf", "scenes.json"])
    assert (model_dir / "robot.urdf").read_bytes() == (SHIPPED_MODEL_STORE / config.robot / "robot.urdf").read_bytes()
    model = onnx.load(str(model_dir / ENCODER_FILE))
    onnx.checker.check_model(model, full_check=True)
    assert max(o.version for o in model.opset_import if o.domain in ("", "ai.onnx")) >= 17
    points_shape = model.graph.input[0].type.tensor_type.shape.dim
    assert model.graph.input[0].name == "points" and points_shape[1].dim_param  # dynamic N
    assert [o.name for o in model.graph.output] == ["centres", "inverse_widths"]
    with np.load(model_dir / HEAD_FILE) as head:
        np.testing.assert_array_equal(head["W1"], network.head.hidden1.weight.detach().numpy().T)
        assert head["w3"].shape == (config.head_widths[1],) and head["b3"].shape == ()
        assert float(head["cost_scale"]) == 2.5
    raw = json.loads(manifest_path.read_text())
    manifest = load_manifest(model_dir)
    assert manifest.config == config and manifest.robot == config.robot
    assert manifest.urdf_sha256 == load_robot(config.robot).urdf_sha256
    assert manifest.files == {name: file_sha256(model_dir / name) for name in (ENCODER_FILE, HEAD_FILE)}
    assert manifest.points_expected == config.points_expected == 2048
    assert manifest.normalisation["point_scale_m"] == config.point_scale_m
    assert manifest.training["dataset_spec"]["robot"] == config.robot
    assert manifest.training["dataset_spec"]["workspaces"] == 6
    assert manifest.training["split"]["heldout_scene_seeds"] == [99]
    assert manifest.training["metrics"]["train_workspaces"] == 5
    assert manifest.training["checkpoint"] == {"format_version": 1, "step": 7, "epoch": 1,
                                               "options": {"seed": 0, "lr": 3e-4}, "training_seconds": 1.5,
                                               "init_from": "base-run"}
    assert manifest.held_out_metrics == {"heldout_rmse_rad": 0.25, "heldout_relative_rmse": 0.1}
    assert {"torch", "onnx", "onnxruntime", "numpy", "c2g"} <= set(manifest.package_versions)
    assert raw["created_utc"].endswith("+00:00")


@pytest.mark.parametrize("count", [1, 37, 2048, 5000])
def test_onnx_encoder_matches_torch_for_any_cloud_size(exported, count):
    network, _, runtime = exported
    points = cloud(np.random.default_rng(count), count, network.config.point_dim).astype(np.float32)
    exported_out = runtime.session.run(["centres", "inverse_widths"], {"points": points[None]})
    with torch.no_grad():
        reference = network.encoder(torch.from_numpy(points)[None])
    for got, want in zip(exported_out, reference, strict=True):
        want = want.numpy()
        np.testing.assert_allclose(got, want, rtol=RTOL, atol=1e-6 * np.abs(want).max())


def test_runtime_costs_and_gradients_match_torch(exported):
    network, _, runtime = exported
    config = network.config
    rng = np.random.default_rng(2)
    points = cloud(rng, 3000, config.point_dim)
    weights = runtime.encode(points)
    prepared = runtime.prepare_points(points)  # what the runtime fed the encoder
    with torch.no_grad():
        centres, inverse_widths = network.encoder(torch.from_numpy(prepared)[None])
    np.testing.assert_allclose(weights.centres, centres[0].numpy(), rtol=RTOL, atol=1e-6)
    np.testing.assert_allclose(weights.inverse_widths, inverse_widths[0].numpy(), rtol=RTOL, atol=1e-6)
    q, g = queries(config, rng, 64)
    cost, grad = runtime.cost_and_gradient(weights, q, g)
    assert np.ptp(cost) > 0.05 * cost.mean()  # the random model is not flat
    torch_cost, torch_grad = torch_cost_and_gradient(network, prepared, q, g)
    np.testing.assert_allclose(cost, torch_cost, rtol=RTOL, atol=1e-6)
    np.testing.assert_allclose(grad, torch_grad, rtol=RTOL, atol=1e-5 * np.abs(torch_grad).max())
    double_cost, double_grad = torch_cost_and_gradient(network, prepared, q, g, torch.float64)
    np.testing.assert_allclose(cost, double_cost, rtol=RTOL, atol=1e-7)
    np.testing.assert_allclose(grad, double_grad, rtol=RTOL, atol=1e-6 * np.abs(double_grad).max())


def test_runtime_gradient_matches_finite_differences(exported):
    """Central differences of the float64 torch network (the runtime's head is float32, too coarse for them;
    small steps also keep clear of the ReLU kinks)."""
    network, _, runtime = exported
    config = network.config
    rng = np.random.default_rng(3)
    points = cloud(rng, 500, config.point_dim)
    weights, prepared = runtime.encode(points), runtime.prepare_points(points)
    q, g = queries(config, rng, 32)
    _, grad = runtime.cost_and_gradient(weights, q, g)
    step = 1e-6

    def f(x):
        return torch_cost_and_gradient(network, prepared, x, g, torch.float64)[0]

    numeric = np.stack([(f(q + step * e) - f(q - step * e)) / (2 * step) for e in np.eye(config.dof)], axis=1)
    np.testing.assert_allclose(grad, numeric, rtol=RTOL, atol=1e-5 * np.abs(numeric).max())


def test_cost_is_periodic_across_pi(exported):
    network, _, runtime = exported
    config = network.config
    rng = np.random.default_rng(4)
    weights = runtime.encode(cloud(rng, 500, config.point_dim))
    q, g = queries(config, rng, 16)
    continuous = np.flatnonzero(config.continuous)
    near_plus, near_minus, wrapped = q.copy(), q.copy(), q.copy()
    near_plus[:, continuous], near_minus[:, continuous] = np.pi - 1e-7, -np.pi + 1e-7
    wrapped[:, continuous] += 2 * np.pi
    for a, b in ((near_plus, near_minus), (q, wrapped)):
        cost_a, grad_a = runtime.cost_and_gradient(weights, a, g)
        cost_b, grad_b = runtime.cost_and_gradient(weights, b, g)
        np.testing.assert_allclose(cost_a, cost_b, rtol=1e-5)
        np.testing.assert_allclose(grad_a, grad_b, rtol=1e-4, atol=1e-5 * np.abs(grad_a).max())
    torch_plus = torch_cost_and_gradient(network, runtime.prepare_points(np.zeros((1, config.point_dim))),
                                         near_plus, g)[0]
    torch_minus = torch_cost_and_gradient(network, runtime.prepare_points(np.zeros((1, config.point_dim))),
                                          near_minus, g)[0]
    np.testing.assert_allclose(torch_plus, torch_minus, rtol=1e-5)


def test_export_refuses_another_robots_directory_and_overwrites_its_own(tmp_path):
    network = random_network("planar2", seed=5)
    write_run(tmp_path / "run", network)
    gen3_dir = tmp_path / "gen3-model"
    gen3_dir.mkdir()
    (gen3_dir / MANIFEST_NAME).write_text(json.dumps({"robot": "gen3"}))
    with pytest.raises(ExportError, match="holds a model for robot 'gen3', this run is for 'planar2'"):
        export_run(tmp_path / "run", gen3_dir)
    assert sorted(p.name for p in gen3_dir.iterdir()) == [MANIFEST_NAME]  # nothing written
    (gen3_dir / MANIFEST_NAME).write_text("{not json")
    with pytest.raises(ExportError, match=r"refusing to overwrite .*cannot read the manifest"):
        export_run(tmp_path / "run", gen3_dir)
    first = export_run(tmp_path / "run", tmp_path / "model")
    second = export_run(tmp_path / "run", tmp_path / "model")
    assert first == second and load_manifest(tmp_path / "model").robot == "planar2"
    assert not [p for p in (tmp_path / "model").iterdir() if p.name.startswith(".")]  # no temporary files left


def test_export_of_a_missing_run_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match=r"holds no checkpoint\.pt"):
        export_run(tmp_path / "nothing", tmp_path / "model")


def test_a_fitted_run_exports_and_serves_like_torch(tmp_path):
    """End to end at tiny sizes: c2g-train dataset and fit, then export_run and the runtime."""
    from training.cli import main
    from training.model.checkpoint import load_model

    data, run = tmp_path / "data", tmp_path / "run"
    assert main(["dataset", "--robot", "planar2", "--workspaces", "3", "--goals", "2", "--grid", "16", "--out",
                 str(data), "--no-progress"]) == 0
    assert main(["fit", "--data", str(data), "--out", str(run), "--encoder-widths", "16,32", "--hof-widths", "32",
                 "--head-widths", "16,16", "--kernels", "16", "--tuples-per-pool", "256", "--workspaces-per-step",
                 "2", "--tuples-per-workspace", "32", "--steps", "5", "--no-progress"]) == 0
    manifest = load_manifest(export_run(run, tmp_path / "model").parent)
    metrics = json.loads((run / "metrics.json").read_text())
    assert manifest.held_out_metrics["heldout_rmse_rad"] == metrics["heldout_rmse_rad"]
    assert manifest.training["split"] == json.loads((run / "split.json").read_text())
    assert manifest.training["dataset_spec"]["workspaces"] == 3 and manifest.config.kernels == 16
    network, _ = load_model(run)
    runtime = C2GRuntime.load(tmp_path / "model")
    points = cloud(np.random.default_rng(6), 700, 2)
    q, g = queries(network.config, np.random.default_rng(7), 20)
    cost, grad = runtime.cost_and_gradient(runtime.encode(points), q, g)
    torch_cost, torch_grad = torch_cost_and_gradient(network, runtime.prepare_points(points), q, g)
    np.testing.assert_allclose(cost, torch_cost, rtol=RTOL, atol=1e-6)
    np.testing.assert_allclose(grad, torch_grad, rtol=RTOL, atol=1e-5 * np.abs(torch_grad).max())


def test_metrics_of_another_step_are_left_out_of_the_manifest(tmp_path):
    """metrics.json from step 5 beside a step-7 checkpoint (a run resumed, then stopped): not this model's figures."""
    write_run(tmp_path / "run", random_network("planar2", seed=5))
    (tmp_path / "run" / "metrics.json").write_text(json.dumps({"steps": 5, "heldout_rmse_rad": 0.5}))
    manifest = load_manifest(export_run(tmp_path / "run", tmp_path / "model").parent)
    assert manifest.training["metrics"] is None and "heldout_rmse_rad" not in manifest.held_out_metrics


def test_the_manifest_records_paths_as_names_outside_the_repository(exported):
    _, manifest_path, _ = exported
    training = json.loads(manifest_path.read_text())["training"]
    assert training["run_dir"] == "run"
    assert training["checkpoint"]["init_from"] == training["metrics"]["init_from"] == "base-run"
