"""Label one workspace of a dataset, and one shard of workspaces (the unit of work of every executor)."""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from pathlib import Path

from service.collision import FastCollisionChecker
from service.robots import load_robot
from service.workspace import Workspace, family_scene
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


def label_workspace(spec: DatasetSpec, index: int) -> WorkspaceRecord:
    """Generate workspace ``index`` of ``spec`` (of its scene family) and its cost-to-go labels (deterministic)."""
    start = time.perf_counter()
    robot = load_robot(spec.robot)
    scene_seed, label_rng = workspace_seeds(spec, index)
    scene = family_scene(spec.scene_family(index), spec.robot, scene_seed)
    workspace = scene.workspace
    checker = FastCollisionChecker(robot, workspace)
    prefer: GoalPreference | None = None
    if spec.region_goals > 0 and scene.goal_regions:
        prefer = functools.partial(scene.tool_in_goal_region, robot)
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


def generate_shard(spec_json: str, out_dir: str, shard: int) -> dict:
    """Label every workspace of shard ``shard`` and write it atomically; returns a small summary.

    Takes the spec as JSON so that process pools and Ray can ship it cheaply.
    """
    from training.dataset.shards import shard_path, write_shard

    spec = DatasetSpec.from_json(spec_json)
    start = time.perf_counter()
    records = [label_workspace(spec, index) for index in spec.shard_workspace_indices(shard)]
    path = write_shard(Path(out_dir), spec, shard, records)
    return {"shard": shard, "workspaces": len(records), "seconds": time.perf_counter() - start,
            "bytes": shard_path(Path(out_dir), shard).stat().st_size, "path": str(path)}
