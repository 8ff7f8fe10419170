"""The table families for any 3-D arm: geometry derived from the robot, scenes.json's override, clear refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from service.errors import InvalidWorkspaceError
from service.robots import load_robot
from service.scenes import family_names, family_scene
from service.scenes.families import arm_geometry
from service.scenes.families_table import ArmGeometry
from service.scenes.register import register_robot_with_scenes
from service.workspace import signed_distance_to_primitives

ARM4 = Path(__file__).resolve().parents[2] / "training" / "data" / "arm4.urdf"
TABLE_FAMILIES = ("bookshelf", "cage", "overhead-bar", "tall-gap")


@pytest.mark.parametrize("robot", ["arm3", "gen3"])
def test_the_derivation_agrees_with_the_built_in_robots_hand_set_geometry(robot: str) -> None:
    hand_set = arm_geometry(robot)
    derived = ArmGeometry.of_robot(load_robot(robot), hand_set.keepout_radius_m)
    assert derived.shoulder_z_m == pytest.approx(hand_set.shoulder_z_m, abs=0.002)
    assert derived.reach_m == pytest.approx(hand_set.reach_m, abs=0.005)
    assert derived.link_radius_m == pytest.approx(hand_set.link_radius_m, abs=0.005 + 1e-9)


@pytest.fixture()
def own_arm(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    register_robot_with_scenes(ARM4, "my-arm", tmp_path)
    monkeypatch.setenv("C2G_MODEL_STORE", str(tmp_path))
    return tmp_path / "my-arm"


def test_an_own_arm_gets_the_table_families_sized_from_its_model(own_arm: Path) -> None:
    assert set(TABLE_FAMILIES) <= set(family_names("my-arm"))
    robot = load_robot("my-arm")
    geometry = arm_geometry("my-arm")
    keepout = json.loads((own_arm / "scenes.json").read_text())["keepout_radius_m"]
    assert geometry == ArmGeometry.of_robot(robot, keepout)
    tips = robot.chain.link_poses(robot.sample_configurations(np.random.default_rng(1), 2000))[:, -1, :3, 3]
    assert np.linalg.norm(tips - [0.0, 0.0, geometry.shoulder_z_m], axis=1).max() <= geometry.reach_m + 1e-9
    for name in TABLE_FAMILIES:
        scene = family_scene(name, "my-arm", 4)
        assert scene.goal_regions and scene.workspace.n_points == 2048
        base = np.array([[0.0, 0.0, z] for z in np.linspace(0.0, geometry.shoulder_z_m + geometry.reach_m, 16)])
        assert signed_distance_to_primitives(scene.workspace.primitives, base).min() >= geometry.keepout_radius_m
        assert scene.workspace.fingerprint == family_scene(name, "my-arm", 4).workspace.fingerprint


def test_scenes_json_may_set_the_family_geometry(own_arm: Path) -> None:
    derived = arm_geometry("my-arm")
    scenes = json.loads((own_arm / "scenes.json").read_text())
    scenes["family_geometry"] = {"link_radius_m": 0.08}
    (own_arm / "scenes.json").write_text(json.dumps(scenes))
    edited = arm_geometry("my-arm")
    assert edited.link_radius_m == 0.08 and edited.reach_m == derived.reach_m
    wide = family_scene("tall-gap", "my-arm", 2).workspace.fingerprint
    scenes["family_geometry"] = {"link_radius_m": derived.link_radius_m}
    (own_arm / "scenes.json").write_text(json.dumps(scenes))
    assert family_scene("tall-gap", "my-arm", 2).workspace.fingerprint != wide  # the gap follows the radius


@pytest.mark.parametrize("bad", [{"reach": 1.0}, {"reach_m": -1.0}, {"reach_m": "far"}, [0.1], {"reach_m": True}])
def test_a_bad_family_geometry_is_refused_with_what_was_expected(own_arm: Path, bad) -> None:
    scenes = json.loads((own_arm / "scenes.json").read_text())
    scenes["family_geometry"] = bad
    (own_arm / "scenes.json").write_text(json.dumps(scenes))
    with pytest.raises(InvalidWorkspaceError, match="family_geometry must be an object with non-negative numbers"):
        family_scene("cage", "my-arm", 0)


def test_a_planar_arm_has_no_table_families() -> None:
    assert "bookshelf" not in family_names("planar2")
    with pytest.raises(InvalidWorkspaceError, match="3-D arms with table scenes"):
        family_scene("bookshelf", "planar2", 0)
