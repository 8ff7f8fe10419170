"""Every model shipped in model_store/ loads (sha256-verified) and evaluates on the serving path."""

from pathlib import Path

import numpy as np
import pytest

from service.model import C2GRuntime, load_manifest
from service.robots import load_robot
from service.scenes import random_workspace

MODEL_STORE = Path(__file__).resolve().parents[3] / "model_store"
SHIPPED = sorted(p.parent.name for p in MODEL_STORE.glob("*/manifest.json"))


def test_at_least_the_planar2_model_is_shipped():
    assert "planar2" in SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_model_loads_verifies_and_predicts(name):
    manifest = load_manifest(MODEL_STORE / name)
    robot = load_robot(name)
    assert manifest.urdf_sha256 == robot.urdf_sha256
    assert (MODEL_STORE / name / "MODEL.md").exists()
    assert sum((MODEL_STORE / name / f).stat().st_size for f in manifest.files) < 25e6
    runtime = C2GRuntime.load(MODEL_STORE / name)
    workspace = random_workspace(name, 987654321)
    weights = runtime.encode(workspace.points_m)
    shuffled = runtime.encode(np.random.default_rng(0).permutation(workspace.points_m))
    np.testing.assert_array_equal(weights.centres, shuffled.centres)
    rng = np.random.default_rng(1)
    q, g = robot.sample_configurations(rng, 64), robot.sample_configurations(rng, 1)[0]
    cost, gradient = runtime.cost_and_gradient(weights, q, g)
    assert np.all(np.isfinite(cost)) and np.all(cost >= 0) and np.all(np.isfinite(gradient))
    # farther from the goal costs more on average: a trained cost-to-go, not noise
    near = runtime.cost(weights, g + rng.uniform(-0.05, 0.05, (64, robot.dof)), g)
    assert near.mean() < cost.mean()


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_model_predicts_near_zero_cost_at_the_goal(name):
    """f(g, g) ≈ 0: the models are trained with (g, g, 0) tuples; below 10% of the held-out mean cost."""
    from service.collision import FastCollisionChecker

    manifest = load_manifest(MODEL_STORE / name)
    robot = load_robot(name)
    runtime = C2GRuntime.load(MODEL_STORE / name)
    workspace = random_workspace(name, 424242)
    goals = robot.sample_configurations(np.random.default_rng(2), 200)
    goals = goals[~FastCollisionChecker(robot, workspace).check(goals)][:50]
    weights = runtime.encode(workspace.points_m)
    at_goal = np.array([runtime.cost(weights, g[None], g)[0] for g in goals])
    mean_cost = manifest.held_out_metrics["heldout_mean_cost_rad"]
    assert at_goal.mean() < 0.1 * mean_cost, (at_goal.mean(), mean_cost)
