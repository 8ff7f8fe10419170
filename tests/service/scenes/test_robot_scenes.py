"""scenes.json: the one loader of every robot's scene data (built-in and own), the defaults registration writes
(given or scaled to the arm's reach), and refusals of bad values naming the file and field."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import pytest

from service.errors import InvalidWorkspaceError
from service.robots import load_robot
from service.scenes import (
    TableCuboidsOptions,
    family_names,
    model_kernels,
    query_min_l1_rad,
    robot_scenes,
    scene_options_for,
)
from service.scenes.families import arm_geometry
from service.scenes.families_table import ArmGeometry
from service.scenes.register import register_robot_with_scenes, scenes_json
from service.scenes.robot_scenes import DEFAULT_MODEL_KERNELS, DEFAULT_QUERY_MIN_L1_RAD

ARM4 = Path(__file__).resolve().parents[2] / "training" / "data" / "arm4.urdf"


def test_registering_writes_scenes_scaled_to_the_reach(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    register_robot_with_scenes(ARM4, "my-arm", tmp_path)
    folder = tmp_path / "my-arm"
    assert sorted(p.name for p in folder.iterdir()) == ["robot.json", "robot.urdf", "scenes.json"]
    scenes = json.loads((folder / "scenes.json").read_text())
    assert scenes["kind"] == "table_cuboids" and 0.6 < scenes["r_max_m"] < 0.7  # 0.7 x the ~0.94 m reach
    monkeypatch.setenv("C2G_MODEL_STORE", str(tmp_path))
    assert scene_options_for("my-arm").r_max_m == pytest.approx(scenes["r_max_m"])


def test_given_settings_and_scenes_are_checked_and_used(tmp_path: Path) -> None:
    settings = tmp_path / "settings.json"
    settings.write_text(json.dumps({"workspace_dim": 3, "continuous_joint_range_rad": [-3.14, 3.14],
                                    "acceleration_limits_rad_s2": [1, 1, 1, 1],
                                    "home_configuration_rad": [0, 0.5, 0, 0], "table": None}))
    scenes = tmp_path / "scenes.json"
    scenes.write_text(json.dumps({"kind": "table_cuboids", "n_boxes_min": 1, "n_boxes_max": 2}))
    store = tmp_path / "store"
    store.mkdir()
    robot = register_robot_with_scenes(ARM4, "arm", store, settings, scenes)
    assert robot.home_configuration_rad.tolist() == [0, 0.5, 0, 0] and robot.settings.table is None
    written = json.loads((store / "arm" / "scenes.json").read_text())
    assert (written["n_boxes_min"], written["n_boxes_max"]) == (1, 2) and written["size_max_m"] > 0
    bad = tmp_path / "bad_scenes.json"
    bad.write_text(json.dumps({"kind": "table_cuboids", "boxes": 3}))
    with pytest.raises(InvalidWorkspaceError, match="unknown fields boxes"):
        register_robot_with_scenes(ARM4, "arm2", store, scenes=bad)




# ----- the one loader of scenes.json: built-in and own robots alike -----------------------------------------------

def test_the_built_in_robots_tables_are_their_scenes_json() -> None:
    gen3, planar2 = robot_scenes("gen3"), robot_scenes("planar2")
    assert (gen3.query_min_l1_rad, gen3.model_kernels) == (2 * math.pi, 128)
    assert (planar2.query_min_l1_rad, planar2.model_kernels) == (math.pi, 64)
    assert robot_scenes("arm3").query_min_l1_rad == math.pi
    assert query_min_l1_rad("gen3", passages=True) == math.pi and query_min_l1_rad("arm3", passages=True) == math.pi / 2
    assert family_names("planar2") == ("random", "circle-gaps")
    assert arm_geometry("gen3") == ArmGeometry(shoulder_z_m=0.285, reach_m=0.9, link_radius_m=0.06,
                                               keepout_radius_m=0.2)
    assert isinstance(scene_options_for("arm3"), TableCuboidsOptions) and scene_options_for("arm3").r_max_m == 0.75
    assert model_kernels("gen3") == 128


def test_registration_writes_every_default_and_the_loader_reads_them(registered: Path, tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    shutil.copytree(registered, tmp_path / "my-arm")
    written = json.loads((tmp_path / "my-arm" / "scenes.json").read_text())
    assert written["families"] == ["random", "bookshelf", "cage", "overhead-bar", "tall-gap"]
    assert (written["query_min_l1_rad"], written["model_kernels"]) == (DEFAULT_QUERY_MIN_L1_RAD, DEFAULT_MODEL_KERNELS)
    monkeypatch.setenv("C2G_MODEL_STORE", str(tmp_path))
    scenes = robot_scenes("my-arm")
    assert scenes.families == tuple(written["families"]) == family_names("my-arm")
    assert (query_min_l1_rad("my-arm"), model_kernels("my-arm")) == (math.pi, 64)


def test_a_folder_without_scenes_json_gets_the_same_defaults(registered: Path, tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    shutil.copytree(registered, tmp_path / "my-arm")
    (tmp_path / "my-arm" / "scenes.json").unlink()
    monkeypatch.setenv("C2G_MODEL_STORE", str(tmp_path))
    scenes = robot_scenes("my-arm")
    assert (scenes.families, scenes.query_min_l1_rad, scenes.model_kernels) == (None, math.pi, 64)
    assert family_names("my-arm") == ("random", "bookshelf", "cage", "overhead-bar", "tall-gap")


@pytest.fixture(scope="module")
def registered(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of ARM4 registered with the default scenes.json (copied by each test that edits it)."""
    store = tmp_path_factory.mktemp("store")
    register_robot_with_scenes(ARM4, "my-arm", store)
    return store / "my-arm"


@pytest.mark.parametrize(("field", "value", "message"), [
    ("query_min_l1_rad", 0, "query_min_l1_rad must be a finite number > 0"),
    ("query_min_l1_rad", -1.0, "query_min_l1_rad must be a finite number > 0"),
    ("query_min_l1_rad", "far", "query_min_l1_rad must be a finite number > 0"),
    ("query_min_l1_rad", True, "query_min_l1_rad must be a finite number > 0"),
    ("query_min_l1_rad", float("nan"), "query_min_l1_rad must be a finite number > 0"),
    ("model_kernels", 0, "model_kernels must be an integer >= 1"),
    ("model_kernels", 1.5, "model_kernels must be an integer >= 1"),
    ("model_kernels", "64", "model_kernels must be an integer >= 1"),
    ("model_kernels", True, "model_kernels must be an integer >= 1"),
    ("families", [], "families must be a non-empty list of distinct scene family names"),
    ("families", "random", "families must be a non-empty list of distinct scene family names"),
    ("families", ["random", "random"], "families must be a non-empty list of distinct scene family names"),
    ("families", [1], "families must be a non-empty list of distinct scene family names"),
    ("families", ["random", "shelf"], "families: unknown scene family 'shelf'; expected some of: random, bookshelf"),
    ("families", ["circle-gaps"], "families: scene family 'circle-gaps' applies to planar arms"),
])
def test_bad_values_in_scenes_json_are_refused_naming_the_file_and_field(
        registered: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, field: str, value, message: str) -> None:
    shutil.copytree(registered, tmp_path / "my-arm")
    path = tmp_path / "my-arm" / "scenes.json"
    scenes = json.loads(path.read_text())
    path.write_text(json.dumps({**scenes, field: value}))
    monkeypatch.setenv("C2G_MODEL_STORE", str(tmp_path))
    with pytest.raises(InvalidWorkspaceError, match=re.escape(str(path)) + ".*" + re.escape(message)):
        family_names("my-arm")
    with pytest.raises(InvalidWorkspaceError, match="given.json.*" + re.escape(message)):  # so does registration
        scenes_json(load_robot("my-arm"), {"kind": "table_cuboids", field: value}, "given.json")
