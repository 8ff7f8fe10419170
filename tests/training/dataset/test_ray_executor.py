"""The same shard tasks on a local Ray instance give the same labels as the process pool."""

import numpy as np
import pytest

from training.cli import main
from training.dataset.reader import LabelDataset

ray = pytest.importorskip("ray", reason="ray is installed by the README's test command; absent here")

ARGS = ["--robot", "planar2", "--workspaces", "3", "--goals", "2", "--grid", "16", "--shard-size", "1",
        "--no-progress"]


def test_ray_auto_starts_a_local_instance_and_matches_the_local_executor(tmp_path, capsys):
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    assert main(["dataset", *ARGS, "--out", str(local)]) == 0
    assert main(["dataset", *ARGS, "--out", str(on_ray), "--ray", "auto", "--workers", "2"]) == 0
    assert "wrote 3 workspaces in 3 shards" in capsys.readouterr().out
    for a, b in zip(LabelDataset(local), LabelDataset(on_ray), strict=True):
        assert a.index == b.index
        np.testing.assert_array_equal(a.costs, b.costs)
