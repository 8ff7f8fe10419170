"""Dataset-generation benchmark: seconds per workspace per robot (one core), and 1 -> 2 worker speed-up.

Per robot, label ``workspaces`` workspaces in process with the paper-like settings of the dataset issue
(planar2 128² grid / 64 goals, arm3 64³ / 32 goals, gen3 PRM 5,000 vertices / 50 goals) and record the
stage timings. Then generate the same small planar2 dataset with 1 and with 2 worker processes.
"""

from __future__ import annotations

import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from benchmarks.report import utc_now, write_report
from service import __version__
from training.dataset.executor import run_dataset
from training.dataset.generate import label_workspace
from training.dataset.spec import DatasetSpec

SETTINGS = {"planar2": {"grid_cells": 128, "goals": 64, "target_s": 0.1},
            "arm3": {"grid_cells": 64, "goals": 32, "target_s": None},
            "gen3": {"prm_vertices": 5000, "goals": 50, "target_s": 30.0}}


@dataclass(frozen=True)
class DatasetBenchmarkOptions:
    robots: tuple[str, ...] = ("planar2", "arm3", "gen3")
    workspaces: int = 3
    scaling_workspaces: int = 64
    seed: int = 0


def _per_robot(name: str, options: DatasetBenchmarkOptions) -> dict:
    settings = dict(SETTINGS[name])
    target = settings.pop("target_s")
    spec = DatasetSpec.create(name, options.workspaces, seed=options.seed, **settings)
    runs = []
    for index in range(options.workspaces):
        record = label_workspace(spec, index)
        runs.append({**record.labels.stats, "seconds_total": record.seconds})
    seconds = [r["seconds_total"] for r in runs]
    return {"settings": settings, "target_s_per_workspace": target, "seconds_per_workspace": seconds,
            "mean_s": float(np.mean(seconds)), "met": None if target is None else bool(np.mean(seconds) <= target),
            "runs": runs}


def _scaling(options: DatasetBenchmarkOptions) -> dict:
    spec = DatasetSpec.create("planar2", options.scaling_workspaces, 64, seed=options.seed, shard_size=4)
    result = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as directory:
            summary = run_dataset(spec, Path(directory), workers=workers, progress=False)
        result[f"workers_{workers}_s"] = summary.seconds
    result["speedup"] = result["workers_1_s"] / result["workers_2_s"]
    result["workspaces"] = options.scaling_workspaces
    return result


def run_dataset_benchmark(options: DatasetBenchmarkOptions, json_path: str | Path) -> int:
    results = {"benchmark": "dataset", "c2g_version": __version__, "options": asdict(options),
               "started": utc_now(), "robots": {}}
    for name in options.robots:
        entry = _per_robot(name, options)
        results["robots"][name] = entry
        target = entry["target_s_per_workspace"]
        verdict = "" if target is None else f" (target <= {target} s: {'met' if entry['met'] else 'MISSED'})"
        print(f"{name:8s} {entry['settings']}: {entry['mean_s']:.2f} s per workspace "
              f"(runs {', '.join(f'{s:.2f}' for s in entry['seconds_per_workspace'])}){verdict}")
    results["scaling"] = _scaling(options)
    scaling = results["scaling"]
    print(f"planar2 {scaling['workspaces']} workspaces: 1 worker {scaling['workers_1_s']:.1f} s, 2 workers "
          f"{scaling['workers_2_s']:.1f} s, speed-up {scaling['speedup']:.2f}x")
    write_report(results, json_path)
    return 0
