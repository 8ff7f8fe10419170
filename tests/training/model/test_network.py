"""C2GNet laws: shapes and sign, features equal the serving numpy features, periodicity, point-set invariances."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from service.model.config import ModelConfig
from service.model.features import configuration_features as numpy_features
from service.scenes.register import register_robot_with_scenes
from training.model import C2GNet, model_config_for
from training.model.network import configuration_features

torch.set_num_threads(1)
SMALL = {"encoder_widths": (16, 32), "hof_widths": (32,), "head_widths": (16, 8)}


def _model(robot: str, kernels: int = 8) -> C2GNet:
    torch.manual_seed(0)
    model = C2GNet(model_config_for(robot, kernels, **SMALL)).double()
    model.head.cost_scale.fill_(2.0)
    return model


def _inputs(config: ModelConfig, batch=2, points=50, tuples=7, seed=0):
    rng = np.random.default_rng(seed)
    lower, upper = np.array(config.lower_rad), np.array(config.upper_rad)
    q = rng.uniform(lower, upper, (batch, tuples, config.dof))
    g = rng.uniform(lower, upper, (batch, tuples, config.dof))
    cloud = rng.uniform(-1, 1, (batch, points, config.point_dim))
    return (torch.from_numpy(a) for a in (cloud, q, g))


def test_model_config_for_follows_the_robot_models():
    planar, arm, gen3 = (model_config_for(r) for r in ("planar2", "arm3", "gen3"))
    assert (planar.kernels, arm.kernels, gen3.kernels) == (64, 64, 128)
    assert planar.continuous == (True, True) and planar.point_dim == 2 and planar.input_dim == 8
    assert arm.continuous == (True, False, False) and arm.point_dim == 3 and arm.input_dim == 8
    assert gen3.dof == 7 and gen3.input_dim == 22 and gen3.lower_rad[1] == pytest.approx(-2.24)
    assert model_config_for("gen3", 32).kernels == 32
    assert ModelConfig.from_dict(gen3.to_dict()) == gen3


def test_an_own_robot_takes_its_kernel_count_from_its_scenes_json(tmp_path, monkeypatch):
    register_robot_with_scenes(Path(__file__).resolve().parents[1] / "data" / "arm4.urdf", "my-arm", tmp_path)
    monkeypatch.setenv("C2G_MODEL_STORE", str(tmp_path))
    assert model_config_for("my-arm").kernels == 64  # the default registration writes
    path = tmp_path / "my-arm" / "scenes.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "model_kernels": 96}))
    assert model_config_for("my-arm").kernels == 96 and model_config_for("my-arm", 16).kernels == 16


@pytest.mark.parametrize("robot", ["planar2", "arm3", "gen3"])
def test_output_shape_and_non_negative(robot):
    model = _model(robot)
    points, q, g = _inputs(model.config)
    cost = model(points, q, g)
    assert cost.shape == (2, 7) and bool((cost >= 0).all())
    centres, inverse_widths = model.encoder(points)
    assert centres.shape == inverse_widths.shape == (2, 8, model.config.input_dim)
    assert bool((inverse_widths >= model.config.min_inverse_width).all())


@pytest.mark.parametrize("robot", ["planar2", "arm3", "gen3"])
def test_torch_features_equal_numpy_features(robot):
    config = model_config_for(robot)
    _, q, _ = _inputs(config, batch=1, tuples=100)
    q = q[0]
    expected = numpy_features(config, q.numpy())
    np.testing.assert_allclose(configuration_features(config, q).numpy(), expected, atol=1e-6)
    np.testing.assert_allclose(configuration_features(config, q.float()).numpy(), expected, atol=1e-6)


@pytest.mark.parametrize("robot", ["planar2", "gen3"])
def test_cost_is_periodic_in_continuous_joints(robot):
    model = _model(robot)
    points, q, g = _inputs(model.config)
    base = model(points, q, g)
    for j in np.flatnonzero(model.config.continuous):
        for which in (0, 1):
            moved = [q.clone(), g.clone()]
            moved[which][..., j] += 2 * math.pi * (1 if j % 2 else -1)
            torch.testing.assert_close(model(points, *moved), base, atol=1e-9, rtol=1e-9)


def test_encoding_ignores_point_order_and_duplicates():
    model = _model("arm3")
    points, q, g = _inputs(model.config, points=64)
    base = model.encoder(points)
    shuffled = points[:, torch.randperm(64)]
    doubled = torch.cat([points, points[:, :20]], dim=1)
    for other in (shuffled, doubled):
        for a, b in zip(model.encoder(other), base, strict=True):
            torch.testing.assert_close(a, b, atol=1e-12, rtol=1e-12)
    torch.testing.assert_close(model(shuffled, q, g), model(points, q, g), atol=1e-12, rtol=1e-12)


def test_kernel_activations_match_the_direct_formula():
    model = _model("gen3")
    points, q, g = _inputs(model.config)
    centres, inverse_widths = model.encoder(points)
    x = torch.cat([model.features(q), model.features(g)], dim=-1)
    direct = torch.exp(-0.5 * ((x[:, :, None] - centres[:, None]) * inverse_widths[:, None]).square().sum(-1))
    torch.testing.assert_close(model.head.activations(x, centres, inverse_widths), direct, atol=1e-10, rtol=1e-8)


def test_head_layer_names_and_cost_scale_buffer():
    state = _model("planar2").state_dict()
    for name in ("hidden1", "hidden2", "output"):
        assert f"head.{name}.weight" in state and f"head.{name}.bias" in state
    assert state["head.hidden1.weight"].shape == (16, 8) and state["head.output.weight"].shape == (1, 8)
    assert state["head.cost_scale"].shape == () and float(state["head.cost_scale"]) == 2.0


def test_gradients_reach_every_parameter():
    model = _model("arm3")
    points, q, g = _inputs(model.config)
    model(points, q, g).square().mean().backward()
    for name, parameter in model.named_parameters():
        assert parameter.grad is not None and bool(parameter.grad.abs().sum() > 0), name


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # the TorchScript exporter (dynamo needs onnxscript)
def test_encoder_exports_to_onnx_with_a_dynamic_point_count(tmp_path):
    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    model = _model("arm3").float().eval()
    path = tmp_path / "encoder.onnx"
    points, _, _ = _inputs(model.config, batch=1, points=40)
    torch.onnx.export(model.encoder, (points.float(),), path, input_names=["points"],
                      output_names=["centres", "inverse_widths"], dynamic_axes={"points": {0: "batch", 1: "points"}},
                      dynamo=False)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    other, _, _ = _inputs(model.config, batch=1, points=333, seed=1)
    exported = session.run(None, {"points": other.float().numpy()})
    with torch.no_grad():
        expected = model.encoder(other.float())
    for a, b in zip(exported, expected, strict=True):
        np.testing.assert_allclose(a, b.numpy(), rtol=1e-5, atol=1e-5)


def test_kernels_start_alive_for_every_robot():
    """The starting widths scale with the input size, so gen3's kernels are not all ~0 at initialisation."""
    import torch

    from service.scenes import random_workspace
    from training.model.network import C2GNet, initial_inverse_width, model_config_for

    assert initial_inverse_width(8) == 2.0
    for name in ("planar2", "gen3"):
        torch.manual_seed(0)
        config = model_config_for(name)
        model = C2GNet(config)
        points = torch.from_numpy(random_workspace(name, 0).points_m.astype("float32"))[None]
        robot_q = torch.rand(1, 256, config.dof) * 2 - 1
        with torch.no_grad():
            centres, inverse_widths = model.encoder(points)
            x = torch.cat([model.features(robot_q), model.features(robot_q.flip(1))], dim=-1)
            kernels = model.head.activations(x, centres, inverse_widths)
        assert kernels.max(dim=-1).values.median() > 1e-3, name
