"""HDF5 shard files: writing one atomically, and streaming workspaces back without loading everything.

Layout of ``shard-NNNNN.h5`` (S workspaces, N points, M goals, V configurations, dof joints):
  attrs: format_version, spec (JSON), metadata (JSON: robot, URDF sha256, generator and labeller
         parameters, package versions), shard
  workspace_index (S,) int64, scene_seed (S,) uint64, primitives (S,) JSON strings,
  points (S, N, dim) float32, free (S, V) bool, goal_indices (S, M) int64,
  configurations (S, V, dof) float64 (roadmaps) or grid_configurations (V, dof) once, with the
  grid_shape attribute (grids),
  costs (S, M, V) float32 chunked per workspace, gzip + shuffle; stats (S,) JSON strings.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import h5py
import numpy as np

from service.robots import load_robot
from service.versions import package_versions
from service.workspace import scene_options_for
from training.dataset.spec import DatasetSpec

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
            "labeller": "grid-dijkstra" if spec.grid_cells else "prm-dijkstra",
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "versions": package_versions(PROVENANCE_PACKAGES)}


def write_shard(out_dir: Path, spec: DatasetSpec, shard: int, records: list) -> Path:
    """Write ``records`` (WorkspaceRecord list) to a temporary file, then rename it into place."""
    final = shard_path(out_dir, shard)
    temporary = final.with_name(f"{final.name}.tmp-{os.getpid()}")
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
    temporary.replace(final)
    return final
