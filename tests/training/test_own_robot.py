"""Bring your own robot, end to end: a 4-DoF arm that is none of the shipped three, from its URDF through
``c2g-train dataset --urdf``, ``fit``, ``evaluate`` and ``export`` to a real ``c2g-serve`` planning for it with the
learned model; beside it, the same arm registered without a model is served with RRT-Connect alone. Bad URDFs
are refused naming the element."""

from __future__ import annotations

import json
import os
from pathlib import Path

import httpx
import pytest

from service.robots import SHIPPED_MODEL_STORE
from tests.service.app.conftest import launch_server  # noqa: F401  (a fixture)
from training.cli import main

ARM4 = Path(__file__).resolve().parent / "data" / "arm4.urdf"


@pytest.fixture
def store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty model store searched before the shipped one (as a user sets C2G_MODEL_STORE)."""
    store = tmp_path / "store"
    store.mkdir()
    monkeypatch.setenv("C2G_MODEL_STORE", f"{store}{os.pathsep}{SHIPPED_MODEL_STORE}")
    return store


def test_an_arm_from_its_urdf_is_trained_exported_and_served(store: Path, tmp_path: Path, launch_server,  # noqa: F811
                                                             capsys: pytest.CaptureFixture) -> None:
    data, run = tmp_path / "data", tmp_path / "run"
    assert main(["dataset", "--urdf", str(ARM4), "--name", "arm4", "--workspaces", "6", "--goals", "8",
                 "--prm-vertices", "400", "--out", str(data), "--no-progress"]) == 0
    assert f"registered robot 'arm4' (4 joints) in {store / 'arm4'}" in capsys.readouterr().out
    assert main(["fit", "--data", str(data), "--out", str(run), "--steps", "40", "--no-progress"]) == 0
    assert main(["evaluate", str(run), "--data", str(data)]) == 0
    assert main(["export", str(run), "--out", str(store / "arm4")]) == 0
    manifest = json.loads((store / "arm4" / "manifest.json").read_text())
    assert manifest["robot"] == "arm4" and manifest["model_config"]["dof"] == 4
    # the same arm, registered but not trained yet
    assert main(["dataset", "--urdf", str(ARM4), "--name", "arm4-untrained", "--workspaces", "1", "--goals", "2",
                 "--prm-vertices", "50", "--out", str(tmp_path / "unused"), "--no-progress"]) == 0

    server = launch_server(C2G_MODEL_STORE=os.environ["C2G_MODEL_STORE"])
    base = server.base_url
    assert httpx.get(f"{base}/robots", timeout=10).json()["robots"] == ["planar2", "arm3", "arm4", "arm4-untrained",
                                                                       "gen3"]
    ready = httpx.get(f"{base}/readyz", timeout=10).json()
    assert "arm4" in ready["models"] and ready["robots_without_model"] == ["arm4-untrained"]
    arm4 = httpx.get(f"{base}/robots/arm4", timeout=10).json()
    assert (arm4["dof"], arm4["planner"]) == (4, "c2g") and arm4["model_version"] == ready["models"]["arm4"]
    untrained = httpx.get(f"{base}/robots/arm4-untrained", timeout=10).json()
    assert (untrained["planner"], untrained["model_version"]) == ("rrtconnect", None)

    for robot, planners in (("arm4", {"c2g", "c2g+rrtconnect"}), ("arm4-untrained", {"rrtconnect"})):
        scene = httpx.post(f"{base}/scenes/random", json={"robot": robot, "seed": 4}, timeout=30).json()
        body = {"robot": robot, "workspace": {"id": scene["workspace"]["id"]}, "start": scene["start"],
                "goal": scene["goal"], "options": {"timeout_ms": 3000}}
        plan = httpx.post(f"{base}/plan", json=body, timeout=60).json()
        assert plan["status"] == "success", plan
        assert plan["planner"] in planners
    cost = httpx.post(f"{base}/cost", json={"robot": "arm4-untrained", "workspace": {"id": scene["workspace"]["id"]},
                                            "starts": [scene["start"]], "goals": [scene["goal"]]}, timeout=30)
    assert cost.status_code == 404 and "no model is served for robot 'arm4-untrained'" in cost.json()["detail"]


def _urdf(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("edit", "expected"), [
    (lambda t: t.replace('<geometry><sphere radius="0.05"/></geometry>',
                         '<geometry><mesh filename="turret.stl"/></geometry>'),
     "link 'turret_link' collision 'turret': mesh file 'turret.stl' not found"),
    (lambda t: t.replace('<limit lower="-1.8" upper="1.8" effort="20" velocity="1.5"/>',
                         '<limit effort="20" velocity="1.5"/>'),
     "joint 'shoulder' (revolute) lacks joint limits"),
    (lambda t: t.replace("</robot>", '<link name="side"/><joint name="branch" type="floating">'
                         '<parent link="upper_link"/><child link="side"/></joint></robot>'),
     "joint 'branch' has type 'floating'; expected one of fixed, revolute, continuous, prismatic"),
], ids=["missing-mesh", "no-limits", "floating-side-joint"])
def test_a_urdf_that_cannot_be_planned_for_is_refused_naming_the_element(store: Path, tmp_path: Path, edit, expected,
                                                                         capsys: pytest.CaptureFixture) -> None:
    urdf = _urdf(tmp_path, edit(ARM4.read_text()))
    assert main(["dataset", "--urdf", str(urdf), "--name", "bad", "--workspaces", "1", "--goals", "1",
                 "--out", str(tmp_path / "data"), "--no-progress"]) == 2
    assert expected in capsys.readouterr().err
    assert not (store / "bad").exists() and not (tmp_path / "data").exists()


def test_urdf_options_need_each_other(store: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    common = ["--workspaces", "1", "--goals", "1", "--out", str(tmp_path / "d"), "--no-progress"]
    assert main(["dataset", "--urdf", str(ARM4), *common]) == 2
    assert "--urdf needs --name" in capsys.readouterr().err
    assert main(["dataset", "--robot", "planar2", "--name", "x", *common]) == 2
    assert "go with --urdf" in capsys.readouterr().err
