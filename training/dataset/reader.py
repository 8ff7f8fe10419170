"""Read a dataset directory: its spec, its complete shards, and workspaces one at a time (streaming)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from training.dataset.spec import DatasetSpec

MANIFEST_NAME = "dataset.json"


class DatasetError(ValueError):
    """A dataset directory that cannot be read; the message says what was expected."""


@dataclass(frozen=True, eq=False)
class WorkspaceSample:
    """One labelled workspace as stored: points (N, dim) m, configurations (V, dof) rad, costs (M, V)."""

    index: int
    scene_seed: int
    points_m: np.ndarray
    primitives: list[dict]
    configurations: np.ndarray
    free: np.ndarray
    goal_indices: np.ndarray
    costs: np.ndarray
    stats: dict


def read_manifest(directory: Path) -> DatasetSpec | None:
    """The spec recorded in ``directory/dataset.json``, or None when there is none."""
    path = Path(directory) / MANIFEST_NAME
    if not path.exists():
        return None
    try:
        return DatasetSpec.from_json(json.dumps(json.loads(path.read_text())["spec"]))
    except (ValueError, KeyError, TypeError) as error:
        raise DatasetError(f"{path} is not a c2g dataset manifest: {error}") from error


class LabelDataset:
    """The complete shards of a dataset directory; workspaces are read lazily, one at a time.

    ``verify`` (default): every present shard is checked first against its sha256 sidecar and its
    header (``integrity.shard_problem``; hashing runs at disk speed); a corrupt one raises DatasetError
    naming the file. Shards written before checksums (no sidecar) are read without that check. Any
    HDF5 read error later also comes as a DatasetError naming the file.
    """

    def __init__(self, directory: Path | str, verify: bool = True) -> None:
        from training.dataset.integrity import shard_problem
        from training.dataset.shards import shard_path

        self.directory = Path(directory)
        spec = read_manifest(self.directory)
        if spec is None:
            raise DatasetError(f"{self.directory} holds no {MANIFEST_NAME}; expected a directory written by "
                               "`c2g-train dataset`")
        self.spec = spec
        self.metadata = json.loads((self.directory / MANIFEST_NAME).read_text()).get("metadata", {})
        self.shard_paths = [shard_path(self.directory, k) for k in range(spec.shard_count)
                            if shard_path(self.directory, k).exists()]
        if verify:
            for k in range(spec.shard_count):
                path = shard_path(self.directory, k)
                problem = shard_problem(path, spec, k) if path.exists() else None
                if problem is not None:
                    raise DatasetError(_corrupt(path, problem))
        self._index: list[tuple[Path, int]] = []
        for path in self.shard_paths:
            with _open_shard(path) as f:
                self._index += [(path, row) for row in range(len(f["workspace_index"]))]

    def __len__(self) -> int:
        return len(self._index)

    @property
    def missing_shards(self) -> list[int]:
        present = {p.name for p in self.shard_paths}
        from training.dataset.shards import SHARD_PATTERN

        return [k for k in range(self.spec.shard_count) if SHARD_PATTERN.format(k) not in present]

    def read(self, position: int) -> WorkspaceSample:
        """The ``position``-th stored workspace (0 <= position < len(self))."""
        if not 0 <= position < len(self._index):
            raise IndexError(f"workspace position {position} out of range; the dataset holds {len(self)}")
        path, row = self._index[position]
        with _open_shard(path) as f:
            return _sample(f, row)

    def __iter__(self) -> Iterator[WorkspaceSample]:
        """Stream every stored workspace in dataset order, holding one shard file open at a time."""
        for path in self.shard_paths:
            with _open_shard(path) as f:
                for row in range(len(f["workspace_index"])):
                    yield _sample(f, row)


def _corrupt(path: Path, problem: str) -> str:
    return (f"shard {path} is corrupt: {problem}; rerun `c2g-train dataset` with the same arguments and --out "
            "to regenerate it")


@contextmanager
def _open_shard(path: Path) -> Iterator[h5py.File]:
    """``h5py.File(path, "r")`` whose HDF5 errors (on opening or reading) become DatasetErrors naming ``path``."""
    try:
        with h5py.File(path, "r") as f:
            yield f
    except (OSError, KeyError, RuntimeError) as error:
        raise DatasetError(_corrupt(path, f"it cannot be read as an HDF5 shard ({type(error).__name__}: "
                                          f"{error})")) from error


def _sample(f: h5py.File, row: int) -> WorkspaceSample:
    configurations = f["grid_configurations"][()] if "grid_configurations" in f else f["configurations"][row]
    return WorkspaceSample(index=int(f["workspace_index"][row]), scene_seed=int(f["scene_seed"][row]),
                           points_m=f["points"][row], primitives=json.loads(f["primitives"][row]),
                           configurations=configurations, free=f["free"][row], goal_indices=f["goal_indices"][row],
                           costs=f["costs"][row], stats=json.loads(f["stats"][row]))
