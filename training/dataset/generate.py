"""Label one workspace of a dataset, and one shard of workspaces (the unit of work of every executor)."""

from __future__ import annotations

import functools
import json
import time
from dataclasses import dataclass
from pathlib import Path

from service.collision import FastCollisionChecker
from service.robots import load_robot
from service.scenes import family_scene
from service.workspace import Workspace
from training.dataset.goals import GoalPreference
from training.dataset.labels import WorkspaceLabels
from training.dataset.spec import DatasetSpec, workspace_seeds


@dataclass(frozen=True, eq=False)
class WorkspaceRecord:
    """One labelled workspace: its dataset index, scene seed, obstacles and labels."""

    index: int
    scene_seed: int
    workspace: Workspace
    labels: WorkspaceLabels
    seconds: float


ROADMAP_CACHE_POINTER = "roadmap-cache.json"
"""A file in a dataset's output folder naming the roadmap cache folder (written by ``c2g-train dataset``)."""


def roadmap_cache_dir(out_dir: Path) -> Path:
    """The roadmap cache of a run writing into ``out_dir``: the folder its pointer file names, else ``out_dir``."""
    pointer = Path(out_dir) / ROADMAP_CACHE_POINTER
    if pointer.exists():
        return Path(json.loads(pointer.read_text())["cache_dir"])
    return Path(out_dir)


def label_workspace(spec: DatasetSpec, index: int, cache_dir: Path | None = None) -> WorkspaceRecord:
    """Generate workspace ``index`` of ``spec`` (of its scene family) and its cost-to-go labels (deterministic).

    ``cache_dir``: the roadmap cache of the "drm" labeller (required for it; the roadmap is built there when
    missing)."""
    start = time.perf_counter()
    robot = load_robot(spec.robot)
    scene_seed, label_rng = workspace_seeds(spec, index)
    scene = family_scene(spec.scene_family(index), spec.robot, scene_seed)
    workspace = scene.workspace
    prefer: GoalPreference | None = None
    if spec.region_goals > 0 and scene.goal_regions:
        prefer = functools.partial(scene.tool_in_goal_region, robot)
    if spec.labeller == "drm":
        from service.roadmap.cache import load_or_build_roadmap
        from training.dataset.drm_labels import DRMOptions, label_drm

        if cache_dir is None:
            raise ValueError("the drm labeller needs a roadmap cache folder (cache_dir); got None")
        roadmap, _ = load_or_build_roadmap(robot, spec.roadmap_spec(index), Path(cache_dir))
        labels = label_drm(robot, roadmap, workspace, DRMOptions(goals=spec.goals), label_rng, prefer,
                           spec.region_goals)
        return WorkspaceRecord(index=index, scene_seed=scene_seed, workspace=workspace, labels=labels,
                               seconds=time.perf_counter() - start)
    checker = FastCollisionChecker(robot, workspace)
    if spec.grid_cells is not None:
        from training.dataset.grid_labels import GridLabelOptions, label_grid

        labels = label_grid(robot, checker, GridLabelOptions(cells_per_joint=spec.grid_cells, goals=spec.goals),
                            label_rng, prefer, spec.region_goals)
    else:
        from training.dataset.prm_labels import PRMLabelOptions, label_prm

        labels = label_prm(robot, checker, PRMLabelOptions(vertices=spec.prm_vertices, goals=spec.goals), label_rng,
                           prefer, spec.region_goals)
    return WorkspaceRecord(index=index, scene_seed=scene_seed, workspace=workspace, labels=labels,
                           seconds=time.perf_counter() - start)


def generate_shard(spec_json: str, out_dir: str, shard: int, cache_dir: str | None = None) -> dict:
    """Label every workspace of shard ``shard`` and write it atomically; returns a small summary.

    Takes the spec as JSON so that process pools and Ray can ship it cheaply. ``cache_dir``: the roadmap cache
    ("drm"); None: ``roadmap_cache_dir(out_dir)``.
    """
    from training.dataset.shards import shard_path, write_shard

    spec = DatasetSpec.from_json(spec_json)
    start = time.perf_counter()
    cache = Path(cache_dir) if cache_dir is not None else roadmap_cache_dir(Path(out_dir))
    records = [label_workspace(spec, index, cache) for index in spec.shard_workspace_indices(shard)]
    path = write_shard(Path(out_dir), spec, shard, records)
    return {"shard": shard, "workspaces": len(records), "seconds": time.perf_counter() - start,
            "bytes": shard_path(Path(out_dir), shard).stat().st_size, "path": str(path)}
