"""Dataset statistics and a figure of one workspace with its cost-to-go over C-space."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from service.robots import load_robot
from training.dataset.reader import LabelDataset


def dataset_statistics(dataset: LabelDataset) -> dict:
    """Counts, label coverage and cost ranges over every stored workspace (streamed)."""
    free_fraction, finite_fraction, means, maxima, seconds = [], [], [], [], []
    for sample in dataset:
        finite = np.isfinite(sample.costs)
        free_fraction.append(float(sample.free.mean()))
        finite_fraction.append(float(finite.mean()))
        if finite.any():
            means.append(float(sample.costs[finite].mean()))
            maxima.append(float(sample.costs[finite].max()))
        seconds.append(float(sample.stats.get("seconds_total", np.nan)))
    spec = dataset.spec
    size = sum(p.stat().st_size for p in dataset.shard_paths)
    return {"robot": spec.robot, "directory": str(dataset.directory), "workspaces": len(dataset),
            "workspaces_expected": spec.workspaces, "shards": len(dataset.shard_paths),
            "shards_missing": dataset.missing_shards, "goals": spec.goals,
            "labeller": f"grid {spec.grid_cells} per joint" if spec.grid_cells else f"PRM {spec.prm_vertices} vertices",
            "free_fraction_mean": float(np.mean(free_fraction)) if free_fraction else float("nan"),
            "finite_cost_fraction_mean": float(np.mean(finite_fraction)) if finite_fraction else float("nan"),
            "cost_mean_rad": float(np.mean(means)) if means else float("nan"),
            "cost_max_rad": float(np.max(maxima)) if maxima else float("nan"),
            "seconds_per_workspace_mean": float(np.nanmean(seconds)) if seconds else float("nan"),
            "bytes_on_disk": size}


def format_statistics(stats: dict) -> str:
    lines = [f"{stats['robot']} dataset in {stats['directory']}: {stats['workspaces']} of "
             f"{stats['workspaces_expected']} workspaces in {stats['shards']} shards"
             + (f" (missing shards: {stats['shards_missing']})" if stats["shards_missing"] else ""),
             f"labels: {stats['labeller']}, {stats['goals']} goals per workspace",
             f"free configurations: {stats['free_fraction_mean']:.1%}; finite costs: "
             f"{stats['finite_cost_fraction_mean']:.1%}; cost mean {stats['cost_mean_rad']:.3f} rad, "
             f"max {stats['cost_max_rad']:.3f} rad",
             f"generation: {stats['seconds_per_workspace_mean']:.2f} s per workspace; "
             f"{stats['bytes_on_disk'] / 1e6:.1f} MB on disk"]
    return "\n".join(lines)


def plot_workspace(dataset: LabelDataset, position: int, goal: int, path: Path) -> None:
    """PNG of a workspace and the cost-to-go to one goal: for grids, a C-space map (slice for 3-D)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sample = dataset.read(position)
    if not 0 <= goal < len(sample.goal_indices):
        raise IndexError(f"goal {goal} out of range; workspace has {len(sample.goal_indices)} goals")
    costs = np.where(np.isfinite(sample.costs[goal]), sample.costs[goal], np.nan)
    goal_q = sample.configurations[sample.goal_indices[goal]]
    figure, (scene, cmap) = plt.subplots(1, 2, figsize=(11, 5))
    points = sample.points_m
    if points.shape[1] == 2:
        scene.scatter(points[:, 0], points[:, 1], s=2, c="k")
    else:
        scene.scatter(points[:, 0], points[:, 1], s=2, c=points[:, 2], cmap="viridis")
    robot = load_robot(dataset.spec.robot)
    joints = robot.forward_kinematics(goal_q[None])[0, :, :3, 3]
    scene.plot(joints[:, 0], joints[:, 1], "o-", color="tab:cyan", linewidth=3, label="arm at the goal")
    scene.legend(loc="upper right")
    scene.set_aspect("equal")
    scene.set_title(f"workspace {sample.index} (seed {sample.scene_seed}), top view")
    scene.set_xlabel("x (m)")
    scene.set_ylabel("y (m)")
    if dataset.spec.grid_cells is not None:
        grid_shape = (dataset.spec.grid_cells,) * sample.configurations.shape[1]
        volume = costs.reshape(grid_shape)
        q = sample.configurations.reshape(*grid_shape, -1)
        if len(grid_shape) == 3:  # slice through the goal's first joint value
            goal_cell = np.unravel_index(sample.goal_indices[goal], grid_shape)
            volume, q = volume[goal_cell[0]], q[goal_cell[0]]
        extent = [q[0, 0, 1], q[0, -1, 1], q[0, 0, 0], q[-1, 0, 0]]
        image = cmap.imshow(volume, origin="lower", extent=extent, aspect="auto", cmap="magma")
        cmap.plot(goal_q[-1], goal_q[-2], "c*", markersize=14)
        cmap.set_xlabel("last joint (rad)")
        cmap.set_ylabel("previous joint (rad)")
        cmap.set_title(f"cost-to-go to goal {goal} (white: collision or unreachable)")
        figure.colorbar(image, ax=cmap, label="cost (rad)")
    else:
        cmap.hist(costs[np.isfinite(costs)], bins=60)
        cmap.set_xlabel("cost-to-go (rad)")
        cmap.set_ylabel("roadmap vertices")
        cmap.set_title(f"cost-to-go distribution to goal {goal}")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
