"""Vendor URDFs as published (example-robot-data: Franka Panda with meshes, UR5, xArm7), registered unedited by one
command, checked and planned for.

The registrations here fit coarser covers and sample fewer configurations than the defaults (CI time); the
figures at the defaults, over 100,000 configurations and 100 problems per robot, come from
``python -m benchmarks.vendor_robots`` (docs/own-robot.md).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
from importlib import metadata
from pathlib import Path

import httpx
import numpy as np
import pytest

from benchmarks.robot_check import dense_configurations
from service.collision.fast_checker import FastCollisionChecker
from service.collision.fcl_checker import FCLCollisionChecker
from service.planner import PlanOptions
from service.planner.planner import plan
from service.robots import load_robot_folder
from service.robots.covers import DEFAULT_MAX_SPHERES
from service.robots.registry import SHIPPED_MODEL_STORE, STORE_ENV
from service.workspace import Workspace
from tests.service.app.conftest import launch_server  # noqa: F401  (a fixture)
from training.cli import main as train_main
from training.register_cli import describe

ROBOTS = {"panda": "panda_description/urdf/panda.urdf", "ur5": "ur_description/urdf/ur5_robot.urdf",
          "xarm7": "xarm_description/urdf/xarm7.urdf"}
COARSE = ["--cover-overshoot", "0.02", "--self-collision-samples", "2000"]
CHECKED_CONFIGURATIONS = 3000


def robot_data_dir() -> Path:
    """The robots/ folder that the example-robot-data wheel installs (it has no Python module)."""
    for file in metadata.distribution("example-robot-data").files or ():
        parts = Path(file).parts
        if parts[-1].endswith(".urdf") and "robots" in parts:
            located = Path(file.locate())
            return located.parents[len(parts) - 1 - parts.index("robots") - 1]
    raise LookupError("example-robot-data installs no URDF")


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    """A store with the three robots registered by ``c2g-train register``, unedited, visible to the stores."""
    store = tmp_path_factory.mktemp("vendor-store")
    previous = os.environ.get(STORE_ENV)
    os.environ[STORE_ENV] = os.pathsep.join([str(store), str(SHIPPED_MODEL_STORE)])
    for name, relative in ROBOTS.items():
        output = io.StringIO()
        with contextlib.redirect_stdout(output):
            code = train_main(["register", "--urdf", str(robot_data_dir() / relative), "--name", name,
                               "--store", str(store), *COARSE])
        assert code == 0, output.getvalue()
        assert f"registered robot {name!r}" in output.getvalue()
    yield store
    if previous is None:
        os.environ.pop(STORE_ENV, None)
    else:
        os.environ[STORE_ENV] = previous


@pytest.mark.parametrize("name", ROBOTS)
def test_the_folder_is_self_contained_and_says_what_was_derived(store: Path, name: str) -> None:
    folder = store / name
    urdf = (folder / "robot.urdf").read_text()
    assert "package://" not in urdf.split("<visual>")[0] or all(
        "meshes/" in line for line in urdf.splitlines() if "<collision" in line)
    meshes = sorted((folder / "meshes").iterdir())
    assert meshes and all(path.stat().st_size > 0 for path in meshes)
    settings = json.loads((folder / "robot.json").read_text())
    assert settings["chain"]["base"] and settings["chain"]["tip"]
    assert settings["derivation"]["self_collision_samples"] == 2000
    for skip in settings["self_collision_skip_pairs"]:
        assert "samples" in skip["reason"]
    spheres = json.loads((folder / "spheres.json").read_text())
    assert spheres["total_spheres"] > 0
    for entry in spheres["shapes"]:  # within the target, unless the sphere budget ran out first
        assert entry["overshoot_m"] <= 0.02 + 1e-6 or len(entry["spheres"]) == DEFAULT_MAX_SPHERES, entry["mesh"]
    robot = load_robot_folder(folder)
    assert robot.dof == {"panda": 7, "ur5": 6, "xarm7": 7}[name]
    assert all(cover is not None for shape, cover in zip(robot.shapes, robot.sphere_covers, strict=True)
               if shape.kind == "mesh")


def test_the_panda_plans_its_arm_and_carries_its_hand() -> None:
    robot_dir = robot_data_dir()
    from service.robots.urdf_loader import load_urdf

    parsed = load_urdf(robot_dir / ROBOTS["panda"])
    assert [j.name for j in parsed.actuated_joints] == [f"panda_joint{k}" for k in range(1, 8)]
    assert parsed.tip_link == "panda_hand"
    assert dict(parsed.locked_joints) == {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    assert {link for link, _ in parsed.riders} >= {"panda_leftfinger", "panda_rightfinger"}


def _scenes(robot, count: int) -> list[Workspace]:
    from service.scenes import random_workspace

    return [random_workspace(robot.name, seed) for seed in range(count)]


@pytest.mark.parametrize("name", ROBOTS)
def test_the_fast_checker_never_calls_free_what_fcl_on_the_meshes_calls_colliding(store: Path, name: str) -> None:
    robot = load_robot_folder(store / name)
    rng = np.random.default_rng(7)
    empty = Workspace.from_points(np.full((1, 3), 50.0))
    violations, false_colliding, fcl_free = 0, 0, 0
    for workspace in [empty, *_scenes(robot, 2)]:
        q = robot.sample_configurations(rng, CHECKED_CONFIGURATIONS // 3)
        fast = FastCollisionChecker(robot, workspace).check(q)
        exact = FCLCollisionChecker(robot, workspace).check(q)
        violations += int((~fast & exact).sum())
        false_colliding += int((fast & ~exact).sum())
        fcl_free += int((~exact).sum())
    assert violations == 0
    print(f"{name}: fast checker calls {false_colliding} of {fcl_free} FCL-free configurations colliding")


@pytest.mark.parametrize("name", ROBOTS)
def test_the_free_share_is_reported_beside_fcls(store: Path, name: str) -> None:
    lines = describe(load_robot_folder(store / name))
    line = next(line for line in lines if "free share" in line)
    fast, exact = (float(part.split("%")[0].split()[-1]) for part in line.split("fast checker")[1].split(","))
    assert 0 < fast <= exact <= 100


@pytest.mark.parametrize("name", ["panda", "xarm7"])
def test_rrt_connect_paths_are_collision_free_under_fcl_on_the_meshes(store: Path, name: str) -> None:
    robot = load_robot_folder(store / name)
    rng = np.random.default_rng(3)
    planned = 0
    for workspace in _scenes(robot, 3):
        exact = FCLCollisionChecker(robot, workspace)
        q = robot.sample_configurations(rng, 400)
        free = q[~exact.check(q)]
        start, goal = free[0], free[-1]
        result = plan(robot, workspace, start, goal, options=PlanOptions(timeout_ms=4000, use_model=False))
        if result.status != "success":
            continue
        path = np.asarray(result.waypoints)
        assert np.allclose(path[0], start) and np.allclose(path[-1], goal)
        assert not exact.check(dense_configurations(path)).any()
        planned += 1
    assert planned >= 2


def test_a_served_panda_draws_its_meshes_and_plans_without_a_model(store: Path, launch_server) -> None:  # noqa: F811
    server = launch_server(C2G_MODEL_STORE=os.pathsep.join([str(store), str(SHIPPED_MODEL_STORE)]))
    robot = httpx.get(f"{server.base_url}/robots/panda", timeout=30).json()
    assert robot["dof"] == 7 and robot["planner"] == "rrtconnect"
    geometry = httpx.get(f"{server.base_url}/robots/panda/geometry", timeout=30).json()
    meshes = [shape for shape in geometry["shapes"] if shape["kind"] == "mesh"]
    assert meshes and all(len(s["vertices_m"]) >= 4 and s["faces"] and s["spheres"] for s in meshes)
    scene = httpx.post(f"{server.base_url}/scenes/random", json={"robot": "panda", "seed": 2}, timeout=60).json()
    body = {"robot": "panda", "workspace": {"id": scene["workspace"]["id"]}, "start": scene["start"],
            "goal": scene["goal"], "options": {"timeout_ms": 8000}}
    result = httpx.post(f"{server.base_url}/plan", json=body, timeout=60)
    assert result.status_code == 200, result.text
    assert result.json()["status"] in ("success", "timeout", "no_path")
    if result.json()["status"] == "success":
        assert result.json()["planner"] == "rrtconnect"


def test_each_is_trained_briefly_exported_and_served_with_its_model(store: Path, tmp_path: Path, launch_server,  # noqa: F811
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """The own-robot flow on the unedited vendor arms: dataset (the default labeller on a small cached roadmap), a
    short fit, export, and a real server planning with each model (its descent, then the repair if it stalls)."""
    trained = tmp_path / "trained"
    monkeypatch.setenv("C2G_CACHE_DIR", str(tmp_path / "cache"))
    for name in ROBOTS:
        shutil.copytree(store / name, trained / name)  # the module's store stays model-free for the tests above
        data, run = tmp_path / f"data-{name}", tmp_path / f"run-{name}"
        assert train_main(["dataset", "--robot", name, "--workspaces", "2", "--goals", "4", "--prm-vertices", "80",
                           "--out", str(data), "--no-progress"]) == 0
        assert train_main(["fit", "--data", str(data), "--out", str(run), "--steps", "20", "--no-progress"]) == 0
        assert train_main(["export", str(run), "--out", str(trained / name)]) == 0
    server = launch_server(C2G_MODEL_STORE=os.pathsep.join([str(trained), str(SHIPPED_MODEL_STORE)]))
    ready = httpx.get(f"{server.base_url}/readyz", timeout=30).json()
    assert set(ROBOTS) <= set(ready["models"])
    for name in ROBOTS:
        assert httpx.get(f"{server.base_url}/robots/{name}", timeout=30).json()["planner"] == "c2g"
        scene = httpx.post(f"{server.base_url}/scenes/random", json={"robot": name, "seed": 3}, timeout=60).json()
        body = {"robot": name, "workspace": {"id": scene["workspace"]["id"]}, "start": scene["start"],
                "goal": scene["goal"], "options": {"timeout_ms": 8000}}
        result = httpx.post(f"{server.base_url}/plan", json=body, timeout=60).json()
        if name == "ur5" and result["status"] != "success":
            # its ±2π joint box is mostly blocked by the table (26 % free under FCL with no obstacles): RRT-Connect
            # needs 5-20 s there (docs/own-robot.md); the answer must still be a clear planning outcome
            assert result["status"] in ("no_path", "timeout") and result["message"], result
            continue
        assert result["status"] == "success", (name, result)
        assert result["planner"].startswith("c2g"), (name, result["planner"])
        robot = load_robot_folder(trained / name)
        exact = FCLCollisionChecker(robot, _scenes(robot, 4)[3])  # the server's scene: random_workspace(name, 3)
        path = np.asarray(result["waypoints"])
        assert np.allclose(path[0], scene["start"]) and np.allclose(path[-1], scene["goal"])
        assert not exact.check(dense_configurations(path)).any()


def test_certified_free_steps_of_a_mesh_robot_stay_free(store: Path) -> None:
    robot = load_robot_folder(store / "panda")
    workspace = _scenes(robot, 1)[0]
    checker = FastCollisionChecker(robot, workspace)
    rng = np.random.default_rng(11)
    q = robot.sample_configurations(rng, 400)
    direction = rng.normal(size=q.shape)
    colliding, steps = checker.check_with_free_steps_validated(q, np.abs(direction))
    free = np.flatnonzero(~colliding & np.isfinite(steps))
    assert free.size > 50 and (steps[free] > 0).all()
    fractions = rng.uniform(-1.0, 1.0, (free.size, 4))
    moved = q[free, None] + (fractions * steps[free, None] * 0.999)[..., None] * direction[free, None]
    moved = moved.reshape(-1, robot.dof)
    inside = np.all((moved >= robot.joint_limits_rad[:, 0]) & (moved <= robot.joint_limits_rad[:, 1]), axis=1)
    assert inside.sum() > 100
    assert not checker.check_validated(moved[inside]).any()


@pytest.mark.parametrize(("edit", "match"), [
    (lambda cover: cover["shapes"][0]["spheres"].__setitem__(slice(None), cover["shapes"][0]["spheres"][:1]),
     "hull vertices uncovered"),
    (lambda cover: cover.pop("shapes"), "is invalid"),
], ids=["shrunk", "malformed"])
def test_an_edited_cover_that_no_longer_holds_its_mesh_is_refused(store: Path, tmp_path: Path, edit, match) -> None:
    import shutil

    from service.errors import URDFError

    folder = tmp_path / "panda"
    shutil.copytree(store / "panda", folder)
    cover = json.loads((folder / "spheres.json").read_text())
    edit(cover)
    (folder / "spheres.json").write_text(json.dumps(cover))
    with pytest.raises(URDFError, match=match):
        load_robot_folder(folder)


@pytest.mark.parametrize(("option", "message"), [
    (["--lock", "panda_finger_joint1"], "expected JOINT=VALUE"),
    (["--lock", "panda_finger_joint1=wide"], "expected JOINT=VALUE"),
    (["--cover-overshoot", "2"], "--cover-overshoot must be in (0, 1) m"),
    (["--tip", "nowhere"], "--tip 'nowhere' is not a link"),
], ids=["lock-without-value", "lock-not-a-number", "overshoot-too-large", "unknown-tip"])
def test_bad_registration_options_are_one_clear_error(tmp_path: Path, option, message, capsys) -> None:
    code = train_main(["register", "--urdf", str(robot_data_dir() / ROBOTS["panda"]), "--name", "bad",
                       "--store", str(tmp_path), *option])
    assert code == 2 and message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing half-written
