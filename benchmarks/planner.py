"""``c2g-bench planner``: the planner against its baselines on unseen workspaces and far-apart, solvable queries.

Per robot: W random workspaces whose scene seeds are not among the shipped model's training scenes (refused if
they are), Q queries each (see ``benchmarks.queries``). Rows: c2g (what /plan does: descent, FCL validation,
RRT-Connect repair, shortcutting), its pure descent (the same runs: did the descent alone reach the goal),
greedy (the descent on joint-space distance, no fallback), RRT-Connect, RRT-smooth (RRT-Connect + shortcutting),
A* on the C-space grid (planar2, arm3), DRM and DRM-smooth (the labeller's cached roadmap invalidated per
workspace, ``benchmarks.drm_baseline``; roadmap robots), and with ``prm`` PRM and PRM-smooth (roadmap build and
invalidation times reported apart). The encoding is computed once per workspace (cached, as the service does)
and reported apart. The JSON holds the settings and per-row summaries; ``--records`` also writes every
per-query record (to a file outside git).

``scenes``: scene families (``service.scenes.families``), each run on the same scene seeds; "random" is the
paper's scenes with far-apart queries, the narrow-passage families use ``benchmarks.family_queries``. With more
than one family the JSON holds one report per family and the comparison table of ``benchmarks.family_report``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks import baselines, family_queries, queries
from benchmarks.report import machine_info, utc_now, write_reports
from service.collision.warm_up import warm_up_checker_kernels
from service.model.manifest import load_manifest
from service.model.runtime import C2GRuntime
from service.planner import Planner, PlanningScene, PlanOptions
from service.planner.descent import warm_up_descent
from service.planner.result import path_length_rad
from service.planner.shortcut import warm_up_shortcut
from service.robots import load_robot, robot_folder
from service.scenes import family_scene, query_min_l1_rad
from training.dataset.spec import DatasetSpec, workspace_seeds
from training.provenance import recorded_path

BASELINE_ROWS = ("rrtconnect", "rrt-smooth", "astar", "drm", "drm-smooth")
GRID_ONLY_ROWS, ROADMAP_ONLY_ROWS = ("astar",), ("drm", "drm-smooth")  # robots with a C-space grid / without


@dataclass(frozen=True)
class PlannerBenchmarkOptions:
    robot: str
    workspaces: int = 50
    queries: int = 10
    seed: int = 0
    timeout_ms: float = 1000.0
    model_dir: Path | None = None  # default model_store/<robot>
    prm: bool = False  # also PRM and PRM-smooth (8,000-vertex roadmap built once per workspace)
    scenes: tuple[str, ...] = ("random",)  # scene families, each on the same seeds
    baselines: tuple[str, ...] = BASELINE_ROWS  # classical rows run beside c2g and greedy


def training_scene_seeds(model_dir: Path) -> set[int]:
    """Scene seeds of every workspace the model was trained on (from its manifest): its dataset's and, for a
    fine-tuned model, those of the datasets its starting weights were trained on."""
    training = load_manifest(model_dir).training if model_dir.exists() else {}
    specs = [training.get("dataset_spec"), *training.get("base_dataset_specs", [])]
    seeds: set[int] = set()
    for spec in filter(None, specs):
        dataset = DatasetSpec.from_json(json.dumps(spec))
        seeds.update(workspace_seeds(dataset, i)[0] for i in range(dataset.workspaces))
    return seeds


def benchmark_scene_seeds(options: PlannerBenchmarkOptions, forbidden: set[int]) -> list[int]:
    rng = np.random.default_rng(np.random.SeedSequence(options.seed, spawn_key=(7,)))
    seeds = [int(s) for s in rng.integers(0, 2**62, options.workspaces)]
    overlap = forbidden.intersection(seeds)
    if overlap:
        raise ValueError(f"benchmark scene seeds {sorted(overlap)[:5]} were used to train the model; pick another "
                         "--seed")
    return seeds


def _timed(function) -> tuple[object, float]:
    began = time.perf_counter()
    value = function()
    return value, (time.perf_counter() - began) * 1e3


def _summary(records: list[dict], reference: dict[str, list[float | None]]) -> dict:
    times = np.array([r["time_ms"] for r in records])
    ok = np.array([r["success"] for r in records])
    summary = {"queries": len(records), "success_rate": float(ok.mean()) if len(ok) else None,
               "time_ms": {"mean": float(times.mean()), "std": float(times.std()), "median": float(np.median(times)),
                           "p95": float(np.percentile(times, 95))} if len(times) else None,
               "collision_checks_mean": float(np.mean([r["checks"] for r in records])) if records else None}
    if records and "pure_time_ms" in records[0]:  # the descent rows: descent + validation alone
        summary["pure_time_ms_mean"] = float(np.mean([r["pure_time_ms"] for r in records]))
        # why the first goal's descent ended, over the queries: goal / stall / blocked / deadline / validation ...
        stops = [r.get("descent_stop") or "none" for r in records]
        summary["descent_stops"] = {stop: stops.count(stop) for stop in sorted(set(stops))}
    lengths = [r["length_rad"] for r in records]
    for name, ref in reference.items():
        ratios = [a / b for a, b in zip(lengths, ref, strict=True) if a is not None and b]
        summary[f"length_vs_{name}"] = ({"mean": float(np.mean(ratios)), "std": float(np.std(ratios)),
                                         "median": float(np.median(ratios)), "pairs": len(ratios)}
                                        if ratios else None)
    return summary


def load_benchmark_model(options: PlannerBenchmarkOptions) -> tuple[Path, C2GRuntime | None, list[int]]:
    """The model directory, its runtime (None when the store has no model) and the unseen scene seeds."""
    model_dir = options.model_dir or robot_folder(options.robot)
    runtime = C2GRuntime.load(model_dir) if (model_dir / "manifest.json").exists() else None
    return model_dir, runtime, benchmark_scene_seeds(options, training_scene_seeds(model_dir))


def benchmark_workspaces(options: PlannerBenchmarkOptions, runtime: C2GRuntime | None, seeds: list[int],
                         family: str = "random") -> Iterator[tuple[int, PlanningScene, queries.Grid | None, list]]:
    """Per scene seed (with a progress bar): the seed, its scene of ``family`` (checkers; encoded with
    ``runtime``), the A* grid (None where the robot has none) and ``options.queries`` solvable (start, goal) pairs
    (far apart for "random", inside/behind the passages otherwise); the query generator is seeded once from
    ``options.seed``, so every benchmark gets the same problems."""
    from tqdm import tqdm

    robot = load_robot(options.robot)
    warm_up_checker_kernels(robot)  # as the service does at start-up: no compilation inside a timed plan
    warm_up_shortcut(robot)
    if runtime is not None:
        warm_up_descent(robot, runtime)
    rng = np.random.default_rng(np.random.SeedSequence(options.seed, spawn_key=(8,)))
    for seed in tqdm(seeds, desc=f"{options.robot} {family} workspaces", unit="ws"):
        info = family_scene(family, options.robot, seed)
        scene = PlanningScene.build(robot, info.workspace, runtime)
        grid = queries.build_grid(scene)
        yield seed, scene, grid, family_queries.passage_queries(scene, info, options.queries, rng, grid)


def run_planner_benchmark(options: PlannerBenchmarkOptions, json_path: Path, md_path: Path | None = None,
                          records_path: Path | None = None) -> int:
    """Run every family of ``options.scenes``; one family: its report; several: the families' reports and the
    comparison table (also written to ``md_path``). ``json_path`` gets the summary, ``records_path`` (if given)
    the whole report with every per-query record."""
    from benchmarks.family_report import families_table

    model_dir, runtime, seeds = load_benchmark_model(options)
    reports = {family: _family_report(options, family, model_dir, runtime, seeds) for family in options.scenes}
    if len(reports) == 1:
        report = next(iter(reports.values()))
    else:
        report = {"benchmark": "planner-families", "created_utc": utc_now(), "machine": machine_info(),
                  "robot": options.robot, "model": recorded_path(model_dir) if runtime else None,
                  "scenes": list(options.scenes), "families": reports}
    table = families_table(options.robot, reports)
    print(table)
    write_reports(report, json_path, records_path)
    if md_path is not None:
        md_path.parent.mkdir(parents=True, exist_ok=True)
        md_path.write_text(table)
        print(f"wrote {md_path}")
    return 0


def _family_report(options: PlannerBenchmarkOptions, family: str, model_dir: Path, runtime: C2GRuntime | None,
                   seeds: list[int]) -> dict:
    baseline_rows = tuple(options.baselines) + (("prm", "prm-smooth") if options.prm else ())
    rows: dict[str, list[dict]] = {"c2g": [], "c2g-pure-descent": [], "greedy": [], **{b: [] for b in baseline_rows}}
    prm_build_ms, drm_build_ms, drm_rejections = [], [], 0
    encode_ms = []
    plan_options = PlanOptions(timeout_ms=options.timeout_ms)
    seconds = options.timeout_ms / 1e3
    for seed, scene, grid, problems in benchmark_workspaces(options, runtime, seeds, family):
        encode_ms.append(scene.encode_ms)
        planner = Planner(scene, plan_options)
        greedy = Planner(scene, PlanOptions(timeout_ms=options.timeout_ms, fallback=False), greedy=True)
        roadmap = None
        if options.prm:
            roadmap = baselines.RoadmapPRM(scene, seed=seed % 2**32)
            prm_build_ms.append(roadmap.build_ms)
        rows_here = [name for name in baseline_rows if (name not in GRID_ONLY_ROWS or grid is not None)
                     and (name not in ROADMAP_ONLY_ROWS or grid is None)]
        drm = None
        if any(name in ROADMAP_ONLY_ROWS for name in rows_here):
            from benchmarks.drm_baseline import DynamicRoadmap

            drm = DynamicRoadmap(scene)
            drm_build_ms.append(drm.build_ms)
        solvers = {name: baselines.make_baseline(name, scene, grid, roadmap, drm) for name in rows_here}
        for number, (start, goal) in enumerate(problems):
            base = {"workspace_seed": seed, "query": number, "start": start.tolist(), "goal": goal.tolist()}
            for name, chosen in (("c2g", planner), ("greedy", greedy)):
                before = scene.check_counts()
                result = chosen.plan(start, goal)
                record = {**base, "success": result.success, "status": result.status.value,
                          "planner": result.planner.value, "time_ms": result.timings_ms.total,
                          "timings_ms": result.timings_ms.as_dict(),
                          "length_rad": result.length_rad if result.success else None,
                          "checks": sum(scene.check_counts().values()) - sum(before.values()),
                          "descent_reached_goal": result.descent_reached_goal,
                          "descent_stop": result.descent_stops[0] if result.descent_stops else None,
                          "pure_time_ms": result.timings_ms.descent + result.timings_ms.validate}
                rows[name].append(record)
                if name == "c2g":
                    rows["c2g-pure-descent"].append({**record, "success": result.descent_reached_goal,
                                                     "length_rad": record["length_rad"]
                                                     if result.descent_reached_goal else None,
                                                     "time_ms": result.timings_ms.descent
                                                     + result.timings_ms.validate})
            for name, solver in solvers.items():
                before = scene.check_counts()
                path, elapsed = _timed(lambda solver=solver, start=start, goal=goal: solver.solve(start, goal, seconds))
                rows[name].append({**base, "success": path is not None, "time_ms": elapsed,
                                   "length_rad": None if path is None else path_length_rad(path),
                                   "checks": sum(scene.check_counts().values()) - sum(before.values())})
        drm_rejections += drm.fcl_rejections if drm is not None else 0
    rows = {name: records for name, records in rows.items() if records or name not in baseline_rows}  # run here
    reference = {name: [r["length_rad"] for r in rows[name]] for name in ("rrt-smooth", "astar") if rows.get(name)}
    summary = {name: _summary(records, reference) for name, records in rows.items() if records}
    report = {"benchmark": "planner", "created_utc": utc_now(), "machine": machine_info(),
              "robot": options.robot, "model": recorded_path(model_dir) if runtime else None, "options": {
                  "workspaces": options.workspaces, "queries": options.queries, "seed": options.seed,
                  "timeout_ms": options.timeout_ms, "scenes": family, "baselines": list(options.baselines),
                  "min_l1_rad": query_min_l1_rad(options.robot, passages=family != "random")},
              "encode_ms": {"median": float(np.median(encode_ms)), "p95": float(np.percentile(encode_ms, 95))},
              "prm_build_ms": {"median": float(np.median(prm_build_ms)), "per_workspace": prm_build_ms}
              if prm_build_ms else None,
              "drm_build_ms": {"median": float(np.median(drm_build_ms)), "per_workspace": drm_build_ms,
                               "fcl_rejections": drm_rejections} if drm_build_ms else None,
              "summary": summary, "records": rows, "workspace_seeds": seeds}
    _print(report)
    return report


def _print(report: dict) -> None:
    if not report["summary"]:
        print(f"{report['robot']} ({report['options']['scenes']} scenes): no solvable queries found")
        return
    print(f"{report['robot']} ({report['options']['scenes']} scenes): {report['options']['workspaces']} workspaces x "
          f"{report['options']['queries']} queries ({report['summary']['c2g']['queries']} found); "
          f"encode median {report['encode_ms']['median']:.2f} ms (once per workspace, not in plan times)")
    print(f"{'row':<18}{'success':>9}{'median ms':>11}{'p95 ms':>9}{'len/RRT-s':>11}{'len/A*':>9}{'checks':>9}")
    for name, s in report["summary"].items():
        def ratio(key, s=s):
            return f"{s[key]['median']:.3f}" if s.get(key) else "-"
        print(f"{name:<18}{s['success_rate']:>9.1%}{s['time_ms']['median']:>11.1f}{s['time_ms']['p95']:>9.1f}"
              f"{ratio('length_vs_rrt-smooth'):>11}{ratio('length_vs_astar'):>9}{s['collision_checks_mean']:>9.0f}")
