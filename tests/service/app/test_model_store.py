"""The model store: verified models by robot, robots without one, and refusals that name the bad file."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
from pathlib import Path

import httpx
import pytest

from service.app.model_store import ModelStoreError, load_model_store

from .conftest import REPO_ROOT, child_env, free_port, serve_command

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


def version_of(folder: Path) -> str:
    """The model version /models and /readyz report: manifest.json's sha256, 16 hex digits."""
    return hashlib.sha256((folder / "manifest.json").read_bytes()).hexdigest()[:16]


def test_a_pinned_version_that_matches_is_served(store: Path) -> None:
    version = version_of(store / "planar2")
    loaded = load_model_store(store, expected={"planar2": version})
    assert loaded.version("planar2") == version and loaded.robots_without_model == ("arm3", "gen3")


def test_a_replaced_model_with_a_rewritten_manifest_is_refused_when_pinned(store: Path) -> None:
    """A consistent but different model (its manifest rewritten to match) verifies: only the pin catches it."""
    pinned = version_of(store / "planar2")
    manifest = json.loads((store / "planar2" / "manifest.json").read_text())
    manifest["created_utc"] = "2001-01-01T00:00:00+00:00"  # stands for another export of the same robot
    (store / "planar2" / "manifest.json").write_text(json.dumps(manifest))
    found = version_of(store / "planar2")
    assert load_model_store(store).version("planar2") == found  # unpinned: served without notice
    with pytest.raises(ModelStoreError) as refused:
        load_model_store(store, expected={"planar2": pinned})
    assert str(refused.value) == (f"C2G_EXPECTED_MODELS: robot 'planar2' is pinned at version {pinned} but its "
                                  f"model ({store / 'planar2' / 'manifest.json'}) has version {found}")


def test_a_pinned_robot_without_a_model_or_store_folder_is_refused(store: Path) -> None:
    pin = "0123456789abcdef"
    with pytest.raises(ModelStoreError, match=rf"robot 'arm3' is pinned at version {pin} but has no model \(no "
                       rf"{store / 'arm3' / 'manifest.json'}\)"):
        load_model_store(store, expected={"arm3": pin})
    with pytest.raises(ModelStoreError, match=rf"robot 'ur5' is pinned at version {pin} but is in none of the "
                       rf"model stores {store}"):
        load_model_store(store, expected={"ur5": pin, "planar2": version_of(store / "planar2")})


@pytest.mark.parametrize("files", [("encoder.onnx",), ("head.npz",), ("encoder.onnx", "head.npz")])
def test_model_files_without_their_manifest_are_refused(store: Path, files: tuple[str, ...]) -> None:
    """A half-copied model folder (manifest.json left behind) must not fall back to RRT-Connect silently."""
    for name in files:
        shutil.copyfile(store / "planar2" / name, store / "arm3" / name)
    with pytest.raises(ModelStoreError, match=rf"model for robot 'arm3' is incomplete: "
                       rf"{store / 'arm3' / files[0]}.* without {store / 'arm3' / 'manifest.json'}"):
        load_model_store(store)
    (store / "planar2" / "manifest.json").unlink()
    with pytest.raises(ModelStoreError, match=r"model for robot 'planar2' is incomplete: .*encoder\.onnx, .*head\.npz"):
        load_model_store(store, ("planar2",))


def test_a_robot_folder_with_only_its_definition_and_notes_has_no_model(store: Path) -> None:
    (store / "arm3" / "MODEL.md").write_text("# not trained yet\n")
    (store / "arm3" / "scenes.json").write_text("{}")
    assert load_model_store(store, ("arm3",)).robots_without_model == ("arm3",)


def test_a_manifest_that_names_a_missing_file_is_refused(store: Path) -> None:
    manifest = json.loads((store / "planar2" / "manifest.json").read_text())
    manifest["files"]["normaliser.npz"] = "0" * 64
    (store / "planar2" / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ModelStoreError, match=rf"{store / 'planar2' / 'normaliser.npz'}: missing; the manifest "
                       rf"lists it"):
        load_model_store(store)


# --- the same refusals from c2g-serve --------------------------------------------------------------------------

def serve_until_exit(tmp_path: Path, **settings: str) -> tuple[int, str]:
    """Run c2g-serve with ``settings``; it must exit by itself (a refusal) -> (exit code, output)."""
    env = child_env(C2G_PORT=str(free_port()), C2G_LOG_LEVEL="warning", **settings)
    result = subprocess.run(serve_command(), cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=120,
                            stdin=subprocess.DEVNULL)
    return result.returncode, result.stdout + result.stderr


def test_c2g_serve_refuses_a_pinned_version_it_does_not_find(store: Path, tmp_path: Path) -> None:
    found = version_of(store / "planar2")
    code, output = serve_until_exit(tmp_path, C2G_MODEL_STORE=str(store),
                                    C2G_EXPECTED_MODELS=f"planar2:{'0' * 16}")
    assert code != 0
    assert (f"robot 'planar2' is pinned at version {'0' * 16} but its model "
            f"({store / 'planar2' / 'manifest.json'}) has version {found}") in output


def test_c2g_serve_refuses_a_bad_pin_setting(tmp_path: Path) -> None:
    code, output = serve_until_exit(tmp_path, C2G_EXPECTED_MODELS="planar2=abc")
    assert code == 1 and "c2g-serve: invalid settings" in output
    assert "expected 'robot:version' pairs joined by ','; got 'planar2=abc'" in output


def test_c2g_serve_refuses_an_incomplete_model_folder(store: Path, tmp_path: Path) -> None:
    shutil.copyfile(store / "planar2" / "encoder.onnx", store / "arm3" / "encoder.onnx")
    code, output = serve_until_exit(tmp_path, C2G_MODEL_STORE=str(store))
    assert code == 1
    assert f"c2g-serve: refusing to start: model for robot 'arm3' is incomplete: {store / 'arm3' / 'encoder.onnx'}" \
        in output


def test_a_pinned_server_is_ready_with_the_pinned_versions(launch_server) -> None:
    pins = {robot: version_of(SHIPPED / robot) for robot in ("planar2", "gen3")}
    server = launch_server(C2G_EXPECTED_MODELS=",".join(f"{robot}:{version}" for robot, version in pins.items()))
    ready = httpx.get(f"{server.base_url}/readyz", timeout=10).json()
    assert ready["status"] == "ready" and {robot: ready["models"][robot] for robot in pins} == pins
