"""HDF5 shard files: writing one atomically, and streaming workspaces back without loading everything.

Layout of ``shard-NNNNN.h5`` (S workspaces, N points, M goals, V configurations, dof joints):
  attrs: format_version, spec (JSON), metadata (JSON: robot, URDF sha256, generator and labeller
         parameters, package versions), shard
  workspace_index (S,) int64, scene_seed (S,) uint64, primitives (S,) JSON strings,
  points (S, N, dim) float32, free (S, V) bool, goal_indices (S, M) int64,
  configurations (S, V, dof) float64 (roadmaps) or grid_configurations (V, dof) once, with the
  grid_shape attribute (grids),
  costs (S, M, V) float32 chunked per workspace, gzip + shuffle; stats (S,) JSON strings.
Beside it, ``shard-NNNNN.h5.sha256``: the sha256 of the file's bytes (``training.dataset.integrity``).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import h5py
import numpy as np

from service.robots import load_robot
from service.scenes import scene_options_for
from service.versions import package_versions
from training.dataset.integrity import checksum_path, file_sha256, write_checksum
from training.dataset.spec import DatasetSpec
from training.dataset.worker_lifetime import ORPHAN_EXIT_STATUS, owner_alive

SHARD_PATTERN = "shard-{:05d}.h5"
_STRING = h5py.string_dtype()
PROVENANCE_PACKAGES = ("c2g", "numpy", "scipy", "python-fcl", "h5py")


def shard_path(out_dir: Path, shard: int) -> Path:
    return Path(out_dir) / SHARD_PATTERN.format(shard)


def dataset_metadata(spec: DatasetSpec) -> dict:
    """Provenance stored with every shard."""
    robot = load_robot(spec.robot)
    options = scene_options_for(spec.robot)
    return {"robot": spec.robot, "urdf_sha256": robot.urdf_sha256, "dof": robot.dof,
            "joint_names": list(robot.joint_names), "joint_limits_rad": robot.joint_limits_rad.tolist(),
            "continuous_joints": robot.continuous_joints.tolist(),
            "scene_generator": {"name": type(options).__name__, "parameters": {
                k: getattr(options, k) for k in options.__dataclass_fields__}},
            "scene_families": list(spec.scene_families),  # workspace i: scene_families[i % len]; "random" above
            "labeller": "grid-dijkstra" if spec.grid_cells else f"{spec.labeller or 'prm'}-dijkstra",
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "versions": package_versions(PROVENANCE_PACKAGES)}


def write_shard(out_dir: Path, spec: DatasetSpec, shard: int, records: list) -> Path:
    """Write ``records`` (WorkspaceRecord list) to a temporary file, then rename it and its checksum into place.

    The sidecar is renamed first: a shard present under its final name always has its digest beside
    it (an interrupted write leaves at most a sidecar without its shard: that shard counts missing).
    In a pool worker whose owner has died, nothing is renamed and the worker exits.
    """
    final = shard_path(out_dir, shard)
    temporary = final.with_name(f"{final.name}.tmp-{os.getpid()}")
    temporary_sum = temporary.with_name(temporary.name + ".sha256")  # also matches shard-*.h5.tmp-*
    first = records[0].labels
    count, goals, configs = len(records), first.costs.shape[0], first.costs.shape[1]
    with h5py.File(temporary, "w") as f:
        f.attrs["format_version"] = spec.format_version
        f.attrs["spec"] = spec.to_json()
        f.attrs["metadata"] = json.dumps(dataset_metadata(spec), sort_keys=True)
        f.attrs["shard"] = shard
        f["workspace_index"] = np.array([r.index for r in records], dtype=np.int64)
        f["scene_seed"] = np.array([r.scene_seed for r in records], dtype=np.uint64)
        f.create_dataset("primitives", data=[json.dumps([p.to_dict() for p in r.workspace.primitives])
                                             for r in records], dtype=_STRING)
        f["points"] = np.stack([r.workspace.points_m for r in records]).astype(np.float32)
        f["free"] = np.stack([r.labels.free for r in records])
        f["goal_indices"] = np.stack([r.labels.goal_indices for r in records]).astype(np.int64)
        if first.grid_shape is None:
            f["configurations"] = np.stack([r.labels.configurations for r in records])
        else:  # the same grid for every workspace: stored once
            f.attrs["grid_shape"] = list(first.grid_shape)
            f.create_dataset("grid_configurations", data=first.configurations, compression="gzip",
                             compression_opts=1)
        costs = f.create_dataset("costs", shape=(count, goals, configs), dtype=np.float32,
                                 chunks=(1, goals, configs), compression="gzip", compression_opts=1, shuffle=True)
        for k, record in enumerate(records):
            costs[k] = record.labels.costs
        f.create_dataset("stats", data=[json.dumps({**r.labels.stats, "seconds_total": r.seconds})
                                        for r in records], dtype=_STRING)
    write_checksum(temporary_sum, file_sha256(temporary), final.name)
    if not owner_alive():  # the run that asked for this shard is gone: leave no file behind
        temporary.unlink(missing_ok=True)
        temporary_sum.unlink(missing_ok=True)
        os._exit(ORPHAN_EXIT_STATUS)
    temporary_sum.replace(checksum_path(final))
    temporary.replace(final)
    return final
