"""Registering your own arm into a model store: the folder it writes, idempotence, and refusals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from service.errors import URDFError
from service.robots import load_robot_folder
from service.robots.register import RobotRegistrationError, register_robot
from service.scenes import random_workspace, scene_options_for

ARM4 = Path(__file__).resolve().parents[2] / "training" / "data" / "arm4.urdf"


def test_registering_writes_urdf_and_settings(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    robot = register_robot(ARM4, "my-arm", tmp_path)
    folder = tmp_path / "my-arm"
    assert sorted(p.name for p in folder.iterdir()) == ["robot.json", "robot.urdf"]  # scenes: the scene layer's
    assert robot.name == "my-arm" and robot.dof == 4
    assert (folder / "robot.urdf").read_bytes() == ARM4.read_bytes()
    monkeypatch.setenv("C2G_MODEL_STORE", str(tmp_path))
    assert 0.6 < scene_options_for("my-arm").r_max_m < 0.7  # no scenes.json: defaults, 0.7 x the ~0.94 m reach
    workspace = random_workspace("my-arm", 3)
    assert 3 <= len(workspace.primitives) <= 6 and workspace.fingerprint == random_workspace("my-arm", 3).fingerprint


def test_extra_files_are_written_into_the_folder_and_their_errors_abort(tmp_path: Path) -> None:
    def write_note(folder: Path, robot) -> None:
        (folder / "note.txt").write_text(f"{robot.dof} joints")

    register_robot(ARM4, "noted", tmp_path, extra_files=write_note)
    assert (tmp_path / "noted" / "note.txt").read_text() == "4 joints"

    def fail(folder: Path, robot) -> None:
        raise URDFError("no notes today")

    with pytest.raises(URDFError, match="no notes today"):
        register_robot(ARM4, "failed", tmp_path, extra_files=fail)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["noted"]  # nothing half-written is left


def test_registering_again_keeps_the_folder_and_edits(tmp_path: Path) -> None:
    register_robot(ARM4, "arm", tmp_path)
    settings = json.loads((tmp_path / "arm" / "robot.json").read_text())
    settings["description"] = "edited by hand"
    (tmp_path / "arm" / "robot.json").write_text(json.dumps(settings))
    assert register_robot(ARM4, "arm", tmp_path).settings.description == "edited by hand"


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
