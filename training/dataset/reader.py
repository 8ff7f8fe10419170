"""Read a dataset directory: its spec, its complete shards, and workspaces one at a time (streaming)."""

from __future__ import annotations

import json
from collections.abc import Iterator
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
    """The complete shards of a dataset directory; workspaces are read lazily, one at a time."""

    def __init__(self, directory: Path | str) -> None:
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
        self._index: list[tuple[Path, int]] = []
        for path in self.shard_paths:
            with h5py.File(path, "r") as f:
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
        with h5py.File(path, "r") as f:
            return _sample(f, row)

    def __iter__(self) -> Iterator[WorkspaceSample]:
        """Stream every stored workspace in dataset order, holding one shard file open at a time."""
        for path in self.shard_paths:
            with h5py.File(path, "r") as f:
                for row in range(len(f["workspace_index"])):
                    yield _sample(f, row)


def _sample(f: h5py.File, row: int) -> WorkspaceSample:
    configurations = f["grid_configurations"][()] if "grid_configurations" in f else f["configurations"][row]
    return WorkspaceSample(index=int(f["workspace_index"][row]), scene_seed=int(f["scene_seed"][row]),
                           points_m=f["points"][row], primitives=json.loads(f["primitives"][row]),
                           configurations=configurations, free=f["free"][row], goal_indices=f["goal_indices"][row],
                           costs=f["costs"][row], stats=json.loads(f["stats"][row]))
