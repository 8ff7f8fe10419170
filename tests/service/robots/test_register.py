"""Registering your own arm into a model store: the folder it writes, idempotence, and refusals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from service.errors import InvalidWorkspaceError, URDFError
from service.robots import load_robot_folder
from service.robots.register import RobotRegistrationError, register_robot
from service.workspace import random_workspace
from service.workspace.robot_scenes import robot_scene_options

ARM4 = Path(__file__).resolve().parents[2] / "training" / "data" / "arm4.urdf"


def test_registering_writes_urdf_settings_and_scenes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    robot = register_robot(ARM4, "my-arm", tmp_path)
    folder = tmp_path / "my-arm"
    assert sorted(p.name for p in folder.iterdir()) == ["robot.json", "robot.urdf", "scenes.json"]
    assert robot.name == "my-arm" and robot.dof == 4
    assert (folder / "robot.urdf").read_bytes() == ARM4.read_bytes()
    scenes = json.loads((folder / "scenes.json").read_text())
    assert scenes["kind"] == "table_cuboids" and 0.6 < scenes["r_max_m"] < 0.7  # 0.7 x the ~0.94 m reach
    monkeypatch.setenv("C2G_MODEL_STORE", str(tmp_path))
    assert robot_scene_options("my-arm").r_max_m == pytest.approx(scenes["r_max_m"])
    workspace = random_workspace("my-arm", 3)
    assert 3 <= len(workspace.primitives) <= 6 and workspace.fingerprint == random_workspace("my-arm", 3).fingerprint


def test_registering_again_keeps_the_folder_and_edits(tmp_path: Path) -> None:
    register_robot(ARM4, "arm", tmp_path)
    settings = json.loads((tmp_path / "arm" / "robot.json").read_text())
    settings["description"] = "edited by hand"
    (tmp_path / "arm" / "robot.json").write_text(json.dumps(settings))
    assert register_robot(ARM4, "arm", tmp_path).settings.description == "edited by hand"


def test_given_settings_and_scenes_are_checked_and_used(tmp_path: Path) -> None:
    settings = tmp_path / "settings.json"
    settings.write_text(json.dumps({"workspace_dim": 3, "continuous_joint_range_rad": [-3.14, 3.14],
                                    "acceleration_limits_rad_s2": [1, 1, 1, 1],
                                    "home_configuration_rad": [0, 0.5, 0, 0], "table": None}))
    scenes = tmp_path / "scenes.json"
    scenes.write_text(json.dumps({"kind": "table_cuboids", "n_boxes_min": 1, "n_boxes_max": 2}))
    store = tmp_path / "store"
    store.mkdir()
    robot = register_robot(ARM4, "arm", store, settings, scenes)
    assert robot.home_configuration_rad.tolist() == [0, 0.5, 0, 0] and robot.settings.table is None
    written = json.loads((store / "arm" / "scenes.json").read_text())
    assert (written["n_boxes_min"], written["n_boxes_max"]) == (1, 2) and written["size_max_m"] > 0
    bad = tmp_path / "bad_scenes.json"
    bad.write_text(json.dumps({"kind": "table_cuboids", "boxes": 3}))
    with pytest.raises(InvalidWorkspaceError, match="unknown fields boxes"):
        register_robot(ARM4, "arm2", store, scenes=bad)


def test_refusals_name_what_was_expected(tmp_path: Path) -> None:
    register_robot(ARM4, "arm", tmp_path)
    other = tmp_path / "other.urdf"
    other.write_text(ARM4.read_text().replace('velocity="2.0"', 'velocity="3.0"'))
    with pytest.raises(RobotRegistrationError, match="already holds a robot 'arm' with a different URDF"):
        register_robot(other, "arm", tmp_path)
    with pytest.raises(RobotRegistrationError, match="lower-case letters"):
        register_robot(ARM4, "My Arm", tmp_path)
    with pytest.raises(RobotRegistrationError, match="is not a directory"):
        register_robot(ARM4, "arm", tmp_path / "missing")
    meshy = tmp_path / "meshy.urdf"
    meshy.write_text(ARM4.read_text().replace('<geometry><sphere radius="0.05"/></geometry>',
                                              '<geometry><mesh filename="turret.stl"/></geometry>'))
    with pytest.raises(URDFError, match=r"link 'turret_link' collision 'turret': mesh file 'turret\.stl' not found"):
        register_robot(meshy, "meshy", tmp_path)
    assert not (tmp_path / "meshy").exists()
    assert load_robot_folder(tmp_path / "arm").dof == 4
