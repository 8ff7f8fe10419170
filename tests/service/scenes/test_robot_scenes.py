"""The scene part of registering your own arm: scenes.json in its folder, given or scaled to the arm's reach."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from service.errors import InvalidWorkspaceError
from service.scenes.robot_scenes import register_robot_with_scenes, robot_scene_options

ARM4 = Path(__file__).resolve().parents[2] / "training" / "data" / "arm4.urdf"


def test_registering_writes_scenes_scaled_to_the_reach(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    register_robot_with_scenes(ARM4, "my-arm", tmp_path)
    folder = tmp_path / "my-arm"
    assert sorted(p.name for p in folder.iterdir()) == ["robot.json", "robot.urdf", "scenes.json"]
    scenes = json.loads((folder / "scenes.json").read_text())
    assert scenes["kind"] == "table_cuboids" and 0.6 < scenes["r_max_m"] < 0.7  # 0.7 x the ~0.94 m reach
    monkeypatch.setenv("C2G_MODEL_STORE", str(tmp_path))
    assert robot_scene_options("my-arm").r_max_m == pytest.approx(scenes["r_max_m"])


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


