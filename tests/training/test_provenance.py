"""recorded_path: inside the repository a repository-relative POSIX path, elsewhere the last name only."""

import os

import pytest

from training.provenance import REPOSITORY_ROOT, recorded_optional, recorded_path, recorded_paths


def test_a_path_inside_the_repository_is_relative_to_its_root():
    assert recorded_path(REPOSITORY_ROOT / "model_store" / "arm3") == "model_store/arm3"
    assert recorded_path(str(REPOSITORY_ROOT / "runs" / "x" / ".." / "arm3")) == "runs/arm3"
    assert recorded_path(REPOSITORY_ROOT) == "."


def test_a_relative_path_is_read_against_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(REPOSITORY_ROOT)
    assert recorded_path("runs/arm3") == "runs/arm3"
    monkeypatch.chdir(tmp_path)
    assert recorded_path("runs/arm3") == "arm3"


def test_a_path_outside_the_repository_is_its_name_only(tmp_path):
    assert recorded_path(tmp_path / "data" / "gen3") == "gen3"
    assert recorded_path("/srv/elsewhere/planar2-goal/") == "planar2-goal"
    assert recorded_path(tmp_path / "inside", root=tmp_path) == "inside"
    assert not os.path.isabs(recorded_path(tmp_path))


def test_recorded_optional_passes_none_and_a_wrong_type_is_refused():
    assert recorded_optional(None) is None and recorded_optional(REPOSITORY_ROOT / "docs") == "docs"
    with pytest.raises(TypeError, match=r"expected a str or os\.PathLike path; got int"):
        recorded_path(3)


def test_recorded_paths_rewrites_absolute_paths_under_path_keys_only():
    raw = {"run_dir": "/srv/elsewhere/arm3", "note": "/srv/kept", "training": {"init_from": "/x/base-run",
           "data_dir": "data/arm3"}, "runs": [{"model": str(REPOSITORY_ROOT / "model_store" / "gen3")}], "n": 3}
    assert recorded_paths(raw) == {"run_dir": "arm3", "note": "/srv/kept",
                                   "training": {"init_from": "base-run", "data_dir": "data/arm3"},
                                   "runs": [{"model": "model_store/gen3"}], "n": 3}
    assert recorded_paths(None) is None
