"""Small model directories built without torch: a hand-written ONNX PointNet (onnx.helper), a random head and
the manifest, so the serving-path tests run with numpy, onnx and onnxruntime alone."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from service.model.config import ModelConfig
from service.model.manifest import ENCODER_FILE, HEAD_FILE, write_manifest
from service.robots import load_robot

onnx = pytest.importorskip("onnx")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402


def small_config(robot_name: str) -> ModelConfig:
    robot = load_robot(robot_name)
    return ModelConfig(robot=robot_name, dof=robot.dof, continuous=tuple(bool(c) for c in robot.continuous_joints),
                       lower_rad=tuple(float(v) for v in robot.joint_limits_rad[:, 0]),
                       upper_rad=tuple(float(v) for v in robot.joint_limits_rad[:, 1]),
                       point_dim=robot.workspace_dim, kernels=12, points_expected=64, point_scale_m=0.5,
                       encoder_widths=(16,), hof_widths=(16,), head_widths=(16, 8))


def encoder_graph(config: ModelConfig, rng: np.random.Generator) -> onnx.ModelProto:
    """points (1, N, point_dim) -> per-point Linear+ReLU -> max over N -> Linear+ReLU -> Linear -> centres and
    softplus(.) + min_inverse_width, like training.model.network.PointNetHOF."""
    width, hof, k, d = config.encoder_widths[0], config.hof_widths[0], config.kernels, config.input_dim

    def init(name, array):
        return numpy_helper.from_array(np.asarray(array, dtype=np.float32), name)

    inits = [init("scale", config.point_scale_m), init("W0", rng.normal(0, 1, (config.point_dim, width))),
             init("b0", rng.normal(0, 0.3, width)), init("W1", rng.normal(0, 0.3, (width, hof))),
             init("b1", rng.normal(0, 0.3, hof)), init("W2", rng.normal(0, 0.02, (hof, 2 * k * d))),
             init("b2", np.concatenate([rng.uniform(-1, 1, k * d), rng.normal(-0.5, 0.3, k * d)])),
             init("minw", config.min_inverse_width), numpy_helper.from_array(np.array([1, 2, k, d]), "shape"),
             numpy_helper.from_array(np.array(0), "zero"), numpy_helper.from_array(np.array(1), "one")]
    nodes = [helper.make_node("Div", ["points", "scale"], ["p"]), helper.make_node("MatMul", ["p", "W0"], ["m0"]),
             helper.make_node("Add", ["m0", "b0"], ["a0"]), helper.make_node("Relu", ["a0"], ["r0"]),
             helper.make_node("ReduceMax", ["r0"], ["pooled"], axes=[1], keepdims=0),
             helper.make_node("MatMul", ["pooled", "W1"], ["m1"]), helper.make_node("Add", ["m1", "b1"], ["a1"]),
             helper.make_node("Relu", ["a1"], ["r1"]), helper.make_node("MatMul", ["r1", "W2"], ["m2"]),
             helper.make_node("Add", ["m2", "b2"], ["a2"]), helper.make_node("Reshape", ["a2", "shape"], ["out"]),
             helper.make_node("Gather", ["out", "zero"], ["centres"], axis=1),
             helper.make_node("Gather", ["out", "one"], ["raw"], axis=1),
             helper.make_node("Softplus", ["raw"], ["sp"]), helper.make_node("Add", ["sp", "minw"], ["inverse_widths"])]
    graph = helper.make_graph(
        nodes, "pointnet_hof", [helper.make_tensor_value_info("points", TensorProto.FLOAT, [1, "N", config.point_dim])],
        [helper.make_tensor_value_info(name, TensorProto.FLOAT, [1, k, d]) for name in ("centres", "inverse_widths")],
        inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    onnx.checker.check_model(model, full_check=True)
    return model


def head_arrays(config: ModelConfig, rng: np.random.Generator) -> dict[str, np.ndarray]:
    k, (h1, h2) = config.kernels, config.head_widths
    arrays = {"W1": rng.normal(0, 1, (k, h1)), "b1": rng.normal(0, 0.2, h1), "W2": rng.normal(0, 0.5, (h1, h2)),
              "b2": rng.normal(0, 0.2, h2), "w3": rng.normal(0, 0.5, h2), "b3": np.array(0.1),
              "cost_scale": np.array(2.5)}
    return {key: value.astype(np.float32) for key, value in arrays.items()}


def build_model_dir(directory: Path, robot_name: str, seed: int = 0) -> Path:
    """A complete, valid model directory for ``robot_name`` -> ``directory``."""
    rng = np.random.default_rng(seed)
    config = small_config(robot_name)
    directory.mkdir(parents=True, exist_ok=True)
    onnx.save(encoder_graph(config, rng), str(directory / ENCODER_FILE))
    np.savez(directory / HEAD_FILE, **head_arrays(config, rng))
    write_manifest(directory, config, training={"dataset_spec": {"robot": robot_name}, "split": None},
                   held_out_metrics={"rmse_rad": 0.1}, package_versions={"numpy": np.__version__})
    return directory


@pytest.fixture(scope="session")
def _built_models(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("models")
    return {name: build_model_dir(root / name, name) for name in ("planar2", "gen3")}


@pytest.fixture
def gen3_model_dir(_built_models, tmp_path) -> Path:
    """A fresh copy of a small gen3 model directory (tests may corrupt it)."""
    return Path(shutil.copytree(_built_models["gen3"], tmp_path / "gen3"))


@pytest.fixture
def planar2_model_dir(_built_models, tmp_path) -> Path:
    return Path(shutil.copytree(_built_models["planar2"], tmp_path / "planar2"))
