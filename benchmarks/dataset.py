"""Dataset-generation benchmark: seconds per workspace per robot (one core), and 1 -> 2 worker speed-up.

Per robot, label ``workspaces`` workspaces in process with the paper-like settings of the dataset issue
(planar2 128² grid / 64 goals, arm3 64³ / 32 goals, gen3 dynamic roadmap of 5,000 vertices / 50 goals, or the
per-workspace PRM with ``labeller="prm"``) and record the stage timings. For the dynamic roadmap the roadmap is
built (or found) in the cache first and reported apart (time, disk size, memory); ``compare_workspaces`` of the
workspaces are also checked against today's fast motion check on the same edges (free disagreements, blocked
share, labels). ``extra_vertices`` repeats the gen3 timing at other roadmap sizes (the paper's 20,000). Then
generate the same small planar2 dataset with 1 and with 2 worker processes.
"""

from __future__ import annotations

import resource
import tempfile
import time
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
            "gen3": {"prm_vertices": 5000, "goals": 50, "target_s": 0.5}}
PRM_TARGET_S = 30.0


@dataclass(frozen=True)
class DatasetBenchmarkOptions:
    robots: tuple[str, ...] = ("planar2", "arm3", "gen3")
    workspaces: int = 3
    scaling_workspaces: int = 64
    seed: int = 0
    labeller: str = "drm"
    cache_dir: str | None = None  # None: a temporary folder (the roadmap is built, and timed, in the run)
    compare_workspaces: int = 1
    extra_vertices: tuple[int, ...] = ()
    scaling: bool = True


def _roadmap_entry(spec: DatasetSpec, cache_dir: Path) -> dict:
    from service.roadmap.cache import load_or_build_roadmap
    from service.robots import load_robot

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    roadmap, info = load_or_build_roadmap(load_robot(spec.robot), spec.roadmap_spec(0), cache_dir)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {**info, "vertices": len(roadmap.vertices), "edges": len(roadmap.edges), "memory_bytes": roadmap.nbytes,
            "peak_rss_growth_bytes": int((peak - before) * 1024), "build_stats": roadmap.stats}


def _compare(spec: DatasetSpec, index: int, cache_dir: Path) -> dict:
    """Today's fast motion check on the same roadmap edges and vertices: disagreements and label differences."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    from service.collision import FastCollisionChecker, MotionResolution, check_motions_validated
    from service.roadmap.cache import load_or_build_roadmap
    from service.roadmap.validity import DRMOptions, invalidate_roadmap
    from service.robots import load_robot
    from service.scenes import family_scene
    from training.dataset.spec import workspace_seeds

    robot = load_robot(spec.robot)
    roadmap, _ = load_or_build_roadmap(robot, spec.roadmap_spec(index), cache_dir)
    workspace = family_scene(spec.scene_family(index), spec.robot, workspace_seeds(spec, index)[0]).workspace
    validity = invalidate_roadmap(robot, roadmap, workspace, DRMOptions(goals=spec.goals))
    start = time.perf_counter()
    checker = FastCollisionChecker(robot, workspace)
    vertex_free = ~checker.check_validated(roadmap.vertices)
    q_from = roadmap.vertices[roadmap.edges[:, 0]]
    today = ~check_motions_validated(checker, q_from, q_from + roadmap.delta, MotionResolution())
    today &= vertex_free[roadmap.edges].all(axis=1)
    seconds_today = time.perf_counter() - start
    mine = validity.edge_free
    goals = np.flatnonzero(validity.vertex_free)[:spec.goals]
    count = len(roadmap.vertices)
    graph = csr_matrix((roadmap.costs[today], tuple(roadmap.edges[today].T)), shape=(count, count))
    ours, theirs = (dijkstra(g, directed=False, indices=goals) for g in (validity.graph(), graph))
    finite = np.isfinite(theirs)
    return {"workspace": index, "edges": len(mine), "free_today": int(today.sum()), "free_drm": int(mine.sum()),
            "free_drm_blocked_today": int((mine & ~today).sum()),
            "vertex_free_drm_blocked_today": int((validity.vertex_free & ~vertex_free).sum()),
            "blocked_drm_free_today_share": float((~mine & today).sum() / max(1, today.sum())),
            "labels_finite_today": int(finite.sum()), "labels_lost": int((finite & ~np.isfinite(ours)).sum()),
            "labels_equal_share": float(np.mean(ours[finite] <= theirs[finite] + 1e-9)),
            "labels_mean_ratio": float(np.mean(ours[finite & np.isfinite(ours)]
                                               / np.maximum(theirs[finite & np.isfinite(ours)], 1e-12))),
            "seconds_todays_check": seconds_today}


def _per_robot(name: str, options: DatasetBenchmarkOptions, cache_dir: Path, vertices: int | None = None) -> dict:
    settings = dict(SETTINGS[name])
    target = settings.pop("target_s")
    if "prm_vertices" in settings:
        settings["labeller"] = options.labeller
        settings["prm_vertices"] = vertices or settings["prm_vertices"]
        target = target if options.labeller == "drm" and vertices is None else (
            None if options.labeller == "drm" else PRM_TARGET_S)
    spec = DatasetSpec.create(name, options.workspaces, seed=options.seed, **settings)
    entry = {}
    if spec.labeller == "drm":
        entry["roadmap"] = _roadmap_entry(spec, cache_dir)
        start = time.perf_counter()  # compiles the kernels (or loads them from numba's cache): not timed below
        label_workspace(spec, 0, cache_dir)
        entry["first_call_s"] = time.perf_counter() - start
    runs = []
    for index in range(options.workspaces):
        record = label_workspace(spec, index, cache_dir)
        runs.append({**record.labels.stats, "seconds_total": record.seconds})
    seconds = [r["seconds_total"] for r in runs]
    entry.update({"settings": settings, "target_s_per_workspace": target, "seconds_per_workspace": seconds,
                  "mean_s": float(np.mean(seconds)),
                  "met": None if target is None else bool(np.mean(seconds) <= target), "runs": runs})
    if spec.labeller == "drm":
        entry["comparison"] = [_compare(spec, index, cache_dir) for index in range(options.compare_workspaces)]
    return entry


def _print_entry(name: str, entry: dict) -> None:
    if "roadmap" in entry:
        roadmap = entry["roadmap"]
        verb = "built" if roadmap["built"] else "loaded"
        print(f"{name:8s} roadmap {roadmap['vertices']} vertices, {roadmap['edges']} edges: {verb} in "
              f"{roadmap['seconds']:.1f} s, {roadmap['bytes'] / 1e6:.1f} MB on disk, "
              f"{roadmap['memory_bytes'] / 1e6:.1f} MB in memory "
              f"(peak RSS +{roadmap['peak_rss_growth_bytes'] / 1e6:.0f} MB)")
    target = entry["target_s_per_workspace"]
    verdict = "" if target is None else f" (target <= {target} s: {'met' if entry['met'] else 'MISSED'})"
    print(f"{name:8s} {entry['settings']}: {entry['mean_s']:.2f} s per workspace "
          f"(runs {', '.join(f'{s:.2f}' for s in entry['seconds_per_workspace'])}){verdict}")
    for c in entry.get("comparison", []):
        print(f"{name:8s} vs today's check, workspace {c['workspace']}: {c['free_drm_blocked_today']} edges free "
              f"here but blocked there (of {c['free_drm']} free), {c['blocked_drm_free_today_share']:.2%} of its "
              f"{c['free_today']} free edges blocked here; labels equal {c['labels_equal_share']:.1%}, mean ratio "
              f"{c['labels_mean_ratio']:.4f}, {c['labels_lost']} of {c['labels_finite_today']} lost "
              f"(today's check took {c['seconds_todays_check']:.1f} s)")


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
    with tempfile.TemporaryDirectory() as temporary:
        cache_dir = Path(options.cache_dir) if options.cache_dir else Path(temporary)
        for name in options.robots:
            entry = _per_robot(name, options, cache_dir)
            results["robots"][name] = entry
            _print_entry(name, entry)
            if "prm_vertices" in SETTINGS[name]:
                for vertices in options.extra_vertices:
                    key = f"{name}@{vertices}"
                    results["robots"][key] = entry = _per_robot(name, options, cache_dir, vertices)
                    _print_entry(key, entry)
    if options.scaling:
        results["scaling"] = _scaling(options)
        scaling = results["scaling"]
        print(f"planar2 {scaling['workspaces']} workspaces: 1 worker {scaling['workers_1_s']:.1f} s, 2 workers "
              f"{scaling['workers_2_s']:.1f} s, speed-up {scaling['speedup']:.2f}x")
    write_report(results, json_path)
    return 0
