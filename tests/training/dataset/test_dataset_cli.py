"""``c2g-train dataset`` / ``inspect`` end to end at tiny sizes: shards, resume, determinism, bad input."""

import json

import h5py
import numpy as np
import pytest

from training.cli import main
from training.dataset.reader import LabelDataset

TINY_PLANAR = ["--robot", "planar2", "--workspaces", "5", "--goals", "3", "--grid", "24", "--shard-size", "2",
               "--no-progress"]


def _costs(directory):
    return {s.index: s.costs for s in LabelDataset(directory)}


def test_dataset_writes_complete_shards_and_metadata(tmp_path, capsys):
    out = tmp_path / "data"
    assert main(["dataset", *TINY_PLANAR, "--out", str(out)]) == 0
    assert "wrote 5 workspaces in 3 shards" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["dataset.json", *(f"shard-0000{k}.h5{suffix}" for k in range(3)
                                                                       for suffix in ("", ".sha256"))]
    with h5py.File(out / "shard-00000.h5", "r") as f:
        metadata = json.loads(f.attrs["metadata"])
        assert metadata["robot"] == "planar2" and len(metadata["urdf_sha256"]) == 64
        assert metadata["scene_generator"]["parameters"]["n_points"] == 2048
        assert "numpy" in metadata["versions"]
        assert f["points"].shape == (2, 2048, 2)
        assert f["costs"].shape == (2, 3, 24 * 24) and f["costs"].chunks == (1, 3, 24 * 24)
        assert json.loads(f["primitives"][0])[0]["type"] == "circle"
    dataset = LabelDataset(out)
    assert len(dataset) == 5 and [s.index for s in dataset] == [0, 1, 2, 3, 4]
    sample = dataset.read(4)
    assert sample.configurations.shape == (576, 2)
    np.testing.assert_array_equal(sample.costs[np.arange(3), sample.goal_indices], 0.0)
    assert not np.isfinite(sample.costs[:, ~sample.free]).any()


def test_resume_regenerates_only_the_missing_shard(tmp_path, capsys):
    out = tmp_path / "data"
    assert main(["dataset", *TINY_PLANAR, "--out", str(out)]) == 0
    before = _costs(out)
    kept = {p.name: p.stat().st_mtime_ns for p in out.glob("shard-*.h5")}
    (out / "shard-00001.h5").unlink()
    (out / "shard-00002.h5.tmp-999").write_bytes(b"partial write of a killed run")
    capsys.readouterr()
    assert main(["dataset", *TINY_PLANAR, "--out", str(out)]) == 0
    assert "wrote 2 workspaces in 1 shards (2 already complete)" in capsys.readouterr().out
    assert not list(out.glob("*.tmp-*"))
    for name in ("shard-00000.h5", "shard-00002.h5"):
        assert (out / name).stat().st_mtime_ns == kept[name]
    after = _costs(out)
    for index, costs in before.items():
        np.testing.assert_array_equal(after[index], costs)


def test_labels_do_not_depend_on_worker_count(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    assert main(["dataset", *TINY_PLANAR, "--out", str(one)]) == 0
    assert main(["dataset", *TINY_PLANAR, "--out", str(two), "--workers", "2"]) == 0
    a, b = _costs(one), _costs(two)
    assert a.keys() == b.keys()
    for index in a:
        np.testing.assert_array_equal(a[index], b[index])
    other_seed = tmp_path / "other"
    assert main(["dataset", *TINY_PLANAR, "--out", str(other_seed), "--seed", "1"]) == 0
    assert not np.array_equal(_costs(other_seed)[0], a[0])


@pytest.mark.parametrize("arguments, message", [
    (["--robot", "planar2", "--workspaces", "0", "--goals", "3"], "--workspaces must be at least 1"),
    (["--robot", "planar2", "--workspaces", "2", "--goals", "0"], "--goals must be at least 1"),
    (["--robot", "planar2", "--workspaces", "2", "--goals", "3", "--prm-vertices", "100"], "--prm-vertices"),
    (["--robot", "gen3", "--workspaces", "2", "--goals", "3", "--grid", "10"], "--grid applies"),
    (["--robot", "planar2", "--workspaces", "2", "--goals", "3", "--workers", "0"], "--workers must be"),
    (["--robot", "planar2", "--workspaces", "2", "--goals", "999", "--grid", "8"], "cannot exceed"),
])
def test_bad_arguments_exit_non_zero_with_a_clear_message(tmp_path, capsys, arguments, message):
    assert main(["dataset", *arguments, "--out", str(tmp_path / "d"), "--no-progress"]) == 2
    assert message in capsys.readouterr().err


def test_an_unknown_robot_is_refused_listing_the_robots_of_the_stores(tmp_path, capsys):
    assert main(["dataset", "--robot", "ur5", "--workspaces", "1", "--goals", "1", "--out", str(tmp_path)]) == 2
    assert "unknown robot 'ur5'; expected one of: planar2, arm3, gen3" in capsys.readouterr().err


def test_a_directory_of_another_dataset_is_refused_and_kept(tmp_path, capsys):
    out = tmp_path / "data"
    assert main(["dataset", *TINY_PLANAR, "--out", str(out)]) == 0
    files = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    status = main(["dataset", "--robot", "arm3", "--workspaces", "1", "--goals", "2", "--grid", "6",
                   "--out", str(out), "--no-progress"])
    assert status == 2
    error = capsys.readouterr().err
    assert "different spec" in error and "robot: 'planar2' vs 'arm3'" in error
    assert {p.name: p.read_bytes() for p in out.iterdir()} == files


def test_inspect_prints_statistics_and_writes_a_cost_map(tmp_path, capsys):
    out = tmp_path / "data"
    assert main(["dataset", *TINY_PLANAR, "--out", str(out)]) == 0
    capsys.readouterr()
    png = tmp_path / "plots" / "costmap.png"
    assert main(["inspect", str(out), "--png", str(png), "--workspace", "1", "--goal", "2"]) == 0
    printed = capsys.readouterr().out
    assert "planar2 dataset" in printed and "5 of 5 workspaces in 3 shards" in printed and "MB on disk" in printed
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_inspect_of_a_non_dataset_directory_fails_clearly(tmp_path, capsys):
    assert main(["inspect", str(tmp_path)]) == 2
    assert "dataset.json" in capsys.readouterr().err


def test_scene_families_alternate_per_workspace(tmp_path):
    from service.scenes import family_workspace
    from training.dataset.spec import workspace_seeds

    out = tmp_path / "data"
    assert main(["dataset", *TINY_PLANAR, "--scenes", "random,circle-gaps", "--out", str(out)]) == 0
    dataset = LabelDataset(out)
    assert dataset.spec.scenes == "random,circle-gaps"
    with h5py.File(out / "shard-00000.h5", "r") as f:
        assert json.loads(f.attrs["metadata"])["scene_families"] == ["random", "circle-gaps"]
    for sample in dataset:
        family = ("random", "circle-gaps")[sample.index % 2]
        assert sample.scene_seed == workspace_seeds(dataset.spec, sample.index)[0]
        expected = family_workspace(family, "planar2", sample.scene_seed)
        np.testing.assert_allclose(sample.points_m, expected.points_m, atol=1e-6)  # stored as float32
    # the default is the paper's random scenes, as before the option existed
    default = tmp_path / "default"
    assert main(["dataset", *TINY_PLANAR, "--out", str(default)]) == 0
    assert LabelDataset(default).spec.scenes == "random"
    np.testing.assert_array_equal(LabelDataset(default).read(0).points_m, dataset.read(0).points_m)


def test_unknown_scene_family_is_refused_with_the_valid_names(tmp_path, capsys):
    assert main(["dataset", *TINY_PLANAR, "--scenes", "random,bookshelf", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert "--scenes: unknown scene family 'bookshelf' for robot 'planar2'" in err
    assert "expected one of: random, circle-gaps" in err


def test_region_goals_put_that_share_of_goals_where_the_family_queries_end(tmp_path):
    from service.robots import load_robot
    from service.scenes import family_scene

    out = tmp_path / "data"
    assert main(["dataset", "--robot", "arm3", "--workspaces", "2", "--goals", "8", "--grid", "20",
                 "--scenes", "bookshelf,random", "--region-goals", "0.5", "--out", str(out), "--no-progress"]) == 0
    dataset = LabelDataset(out)
    assert dataset.spec.region_goals == 0.5
    robot = load_robot("arm3")
    shelf, random_scene = dataset.read(0), dataset.read(1)
    assert shelf.stats["preferred_goals"] == 4 and random_scene.stats["preferred_goals"] == 0
    scene = family_scene("bookshelf", "arm3", shelf.scene_seed)
    inside = scene.tool_in_goal_region(robot, shelf.configurations[shelf.goal_indices])
    assert inside.sum() == 4  # exactly the share: the other goals were drawn outside the compartments
    # every configuration the preference flags really has its tool point in a compartment
    tips = robot.chain.link_poses(shelf.configurations[shelf.goal_indices][inside])[:, -1, :3, 3]
    assert (scene.region_of(tips, scene.goal_regions) >= 0).all()


@pytest.mark.parametrize(("extra", "message"), [
    (["--scenes", "bookshelf", "--region-goals", "1.5"], "--region-goals must be a share in [0, 1]"),
    (["--region-goals", "0.5"], "--region-goals needs a scene family with goal regions"),
])
def test_bad_region_goals_are_refused(tmp_path, capsys, extra, message):
    arguments = ["dataset", "--robot", "arm3", "--workspaces", "1", "--goals", "2", "--grid", "6", *extra]
    assert main([*arguments, "--out", str(tmp_path / "d"), "--no-progress"]) == 2
    assert message in capsys.readouterr().err


def test_region_goals_on_a_roadmap_add_vertices_in_the_regions(tmp_path):
    from service.robots import load_robot
    from service.scenes import family_scene
    from training.dataset.prm_labels import PREFERRED_VERTEX_FACTOR

    out = tmp_path / "data"
    assert main(["dataset", "--robot", "gen3", "--workspaces", "1", "--goals", "8", "--prm-vertices", "300",
                 "--labeller", "prm", "--scenes", "cage", "--region-goals", "0.5", "--out", str(out),
                 "--no-progress"]) == 0
    sample = LabelDataset(out).read(0)
    scene = family_scene("cage", "gen3", sample.scene_seed)
    inside = scene.tool_in_goal_region(load_robot("gen3"), sample.configurations)
    assert len(sample.configurations) == 300  # the roadmap keeps its size
    # uniform samples almost never reach into the cage; the seeded vertices do
    assert inside.sum() >= PREFERRED_VERTEX_FACTOR * 4
    assert sample.stats["preferred_goals"] == 4 and inside[sample.goal_indices].sum() == 4
