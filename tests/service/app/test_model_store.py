"""The model store: verified models by robot, robots without one, and refusals that name the bad file."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from service.app.model_store import ModelStoreError, load_model_store

from .conftest import REPO_ROOT

SHIPPED = REPO_ROOT / "model_store"
ROBOTS = ("planar2", "arm3", "gen3")


def robot_only(store: Path, robot: str) -> None:
    """The robot's definition without a model (a robot not trained yet)."""
    (store / robot).mkdir()
    for name in ("robot.urdf", "robot.json"):
        shutil.copyfile(SHIPPED / robot / name, store / robot / name)


@pytest.fixture
def store(tmp_path: Path) -> Path:
    shutil.copytree(SHIPPED / "planar2", tmp_path / "planar2")
    robot_only(tmp_path, "arm3")
    robot_only(tmp_path, "gen3")
    (tmp_path / "notes").mkdir()  # a folder without robot.urdf is not a robot
    return tmp_path


def test_models_present_are_served_and_the_rest_listed(store: Path) -> None:
    assert load_model_store(store).robots_without_model == ("arm3", "gen3")  # every robot of the store
    loaded = load_model_store(store, ROBOTS)
    assert list(loaded.models) == ["planar2"]
    assert loaded.robots_without_model == ("arm3", "gen3")
    model = loaded.models["planar2"]
    assert model.manifest["robot"] == "planar2" and len(model.version) == 16
    assert loaded.runtime("planar2") is model.runtime and loaded.runtime("gen3") is None
    assert loaded.version("gen3") is None


@pytest.mark.parametrize("name", ["encoder.onnx", "head.npz"])
def test_a_changed_file_is_named(store: Path, name: str) -> None:
    target = store / "planar2" / name
    data = bytearray(target.read_bytes())
    data[len(data) // 2] ^= 0xFF
    target.write_bytes(bytes(data))
    with pytest.raises(ModelStoreError, match=rf"model for robot 'planar2' failed verification: {target}: sha256"):
        load_model_store(store, ROBOTS)


def test_a_missing_file_and_a_broken_manifest_are_named(store: Path) -> None:
    (store / "planar2" / "head.npz").unlink()
    with pytest.raises(ModelStoreError, match=r"head.npz: missing"):
        load_model_store(store, ROBOTS)
    (store / "planar2" / "manifest.json").write_text("{not json")
    with pytest.raises(ModelStoreError, match=r"manifest.json: cannot read the manifest"):
        load_model_store(store, ROBOTS)


def test_a_model_in_another_robots_folder_is_refused(store: Path) -> None:
    for name in ("manifest.json", "encoder.onnx", "head.npz"):
        shutil.copyfile(store / "planar2" / name, store / "arm3" / name)
    manifest = json.loads((store / "arm3" / "manifest.json").read_text())
    assert manifest["robot"] == "planar2"
    with pytest.raises(ModelStoreError, match=r"manifest is for robot 'planar2'; expected 'arm3'"):
        load_model_store(store, ROBOTS)


def test_a_missing_or_empty_store_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ModelStoreError, match="is not a directory; set C2G_MODEL_STORE"):
        load_model_store(tmp_path / "nope", ROBOTS)
    with pytest.raises(ModelStoreError, match="no robot in the model store"):
        load_model_store(tmp_path)


def test_several_stores_are_searched_in_order(store: Path, tmp_path_factory: pytest.TempPathFactory) -> None:
    first = tmp_path_factory.mktemp("first")
    robot_only(first, "planar2")  # shadows the trained planar2 of the second store
    loaded = load_model_store(f"{first}:{store}")
    assert loaded.models == {} and loaded.robots_without_model == ("planar2", "arm3", "gen3")
    assert loaded.stores == (first, store)
