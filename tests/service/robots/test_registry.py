"""Robots from model stores: folders with robot.urdf, several stores in order, derived settings, clear errors."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from service.errors import UnknownRobotError, URDFError
from service.robots import (
    SHIPPED_MODEL_STORE,
    RobotStoreError,
    available_robot_names,
    default_stores,
    load_robot,
    load_robot_folder,
    parse_stores,
    robot_folders,
)

ARM4 = Path(__file__).resolve().parents[2] / "training" / "data" / "arm4.urdf"


def test_the_shipped_store_holds_the_three_robots_fewest_joints_first(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("C2G_MODEL_STORE", raising=False)
    assert default_stores() == (SHIPPED_MODEL_STORE,)
    assert available_robot_names() == ("planar2", "arm3", "gen3")
    assert load_robot("gen3").urdf_path == SHIPPED_MODEL_STORE / "gen3" / "robot.urdf"


def test_stores_come_from_the_environment_in_order(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    (tmp_path / "arm4").mkdir()
    shutil.copyfile(ARM4, tmp_path / "arm4" / "robot.urdf")
    monkeypatch.setenv("C2G_MODEL_STORE", f"{tmp_path}{os.pathsep}{SHIPPED_MODEL_STORE}")
    assert default_stores() == (tmp_path, SHIPPED_MODEL_STORE)
    assert available_robot_names() == ("planar2", "arm3", "arm4", "gen3")
    arm4 = load_robot("arm4")
    assert arm4.dof == 4 and arm4.settings.workspace_dim == 3  # settings derived: no robot.json
    assert arm4.settings.table is not None and arm4.settings.table_skip_links == ("base_link",)


def test_the_first_store_wins_a_name_held_twice(tmp_path: Path) -> None:
    (tmp_path / "gen3").mkdir()
    shutil.copyfile(ARM4, tmp_path / "gen3" / "robot.urdf")  # a 4-joint arm called gen3
    folders = robot_folders((tmp_path, SHIPPED_MODEL_STORE))
    assert folders["gen3"] == tmp_path / "gen3"
    assert load_robot("gen3", (tmp_path, SHIPPED_MODEL_STORE)).dof == 4
    assert load_robot("gen3", (SHIPPED_MODEL_STORE,)).dof == 7


def test_folders_without_robot_urdf_are_not_robots(tmp_path: Path) -> None:
    (tmp_path / "notes").mkdir()
    (tmp_path / "README.md").write_text("not a robot")
    assert robot_folders((tmp_path,)) == {}
    with pytest.raises(URDFError, match=r"holds no robot\.urdf"):
        load_robot_folder(tmp_path / "notes")


def test_bad_stores_and_unknown_robots_say_what_was_expected(tmp_path: Path) -> None:
    with pytest.raises(RobotStoreError, match="is not a directory; set C2G_MODEL_STORE"):
        robot_folders((tmp_path / "missing",))
    with pytest.raises(RobotStoreError, match="no model store given"):
        parse_stores(os.pathsep)
    with pytest.raises(UnknownRobotError, match="unknown robot 'ur5'; expected one of: planar2, arm3, gen3"):
        load_robot("ur5", (SHIPPED_MODEL_STORE,))


def test_a_robot_rewritten_in_place_is_loaded_again(tmp_path: Path) -> None:
    (tmp_path / "arm").mkdir()
    shutil.copyfile(ARM4, tmp_path / "arm" / "robot.urdf")
    first = load_robot_folder(tmp_path / "arm")
    assert load_robot_folder(tmp_path / "arm") is first  # cached
    text = ARM4.read_text().replace('velocity="2.0"', 'velocity="2.5"')
    (tmp_path / "arm" / "robot.urdf").write_text(text)
    os.utime(tmp_path / "arm" / "robot.urdf", (first.urdf_path.stat().st_atime, first.urdf_path.stat().st_mtime + 5))
    again = load_robot_folder(tmp_path / "arm")
    assert again is not first and again.velocity_limits_rad_s[-1] == 2.5
