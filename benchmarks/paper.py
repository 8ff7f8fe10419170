"""``c2g-bench paper``: the paper's planning-time and path-length comparison (Tables I and II of the c2g-HOF
paper) on unseen workspaces and far-apart, solvable queries, with the same problems, the same collision
checkers and the same time limit for every planner.

Rows: c2g pure descent (the descent and its FCL validation alone: success when the descent reached the goal),
c2g with repair (what ``/plan`` does: descent, validation, RRT-Connect repair, shortcutting), A* on the paper's
C-space grid (planar2, arm3), RRT, RRT-Connect, RRT-smooth (RRT-Connect + shortcutting), PRM and PRM-smooth
(roadmap of ``prm_vertices`` built once per workspace, its build time reported apart). Workspaces and queries
come from ``benchmarks.planner`` / ``benchmarks.queries`` (training scene seeds refused). The workspace encoding
is computed once per workspace (cached, as the service does); it is reported apart and in "total + encode".
Path lengths are normalised per query by A* (planar2, arm3) or RRT-smooth (gen3). The JSON holds the settings
and per-row summaries; ``--records`` also writes every per-query record (to a file outside git), ``--md`` the
markdown table and ``--plots`` PNGs (time box plots, an example trajectory).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks import baselines, queries
from benchmarks.planner import PlannerBenchmarkOptions, benchmark_workspaces, load_benchmark_model
from benchmarks.report import machine_info, utc_now, write_reports
from service.planner import Planner, PlanOptions
from service.planner.result import path_length_rad
from service.robots import load_robot
from service.scenes import query_min_l1_rad
from training.provenance import recorded_path

C2G_ROWS = ("c2g-pure-descent", "c2g")
SAMPLED_ROWS = ("astar", "rrt", "rrtconnect", "rrt-smooth", "prm", "prm-smooth")
ROW_LABELS = {"c2g-pure-descent": "c2g pure descent", "c2g": "c2g with repair (/plan)", "astar": "A*",
              "rrt": "RRT", "rrtconnect": "RRT-Connect", "rrt-smooth": "RRT-smooth", "prm": "PRM",
              "prm-smooth": "PRM-smooth"}


@dataclass(frozen=True)
class PaperBenchmarkOptions:
    robot: str
    workspaces: int = 200
    queries: int = 50
    seed: int = 0
    timeout_ms: float = 1000.0
    prm_vertices: int = 8000
    model_dir: Path | None = None  # default model_store/<robot>


def reference_row(robot: str) -> str:
    """The row path lengths are normalised by: A* where the robot has the paper's grid, else RRT-smooth."""
    return "astar" if robot in queries.GRID_CELLS else "rrt-smooth"


def _stats(values) -> dict | None:
    values = np.asarray([v for v in values if v is not None], dtype=float)
    if not len(values):
        return None
    return {"mean": float(values.mean()), "std": float(values.std()), "median": float(np.median(values)),
            "p95": float(np.percentile(values, 95)), "n": len(values)}


def summarise(rows: dict[str, list[dict]], reference: str) -> dict:
    """Per row: success rate, time stats (all queries, failures at their elapsed time), c2g stage times, path
    length normalised per query by ``reference`` (pairs where both succeeded), collision checks per query."""
    ref = [r["length_rad"] for r in rows[reference]]
    summary = {}
    for name, records in rows.items():
        if not records:
            continue
        ratios = [a / b for a, b in zip((r["length_rad"] for r in records), ref, strict=True) if a is not None and b]
        row = {"queries": len(records), "success_rate": float(np.mean([r["success"] for r in records])),
               "time_ms": _stats(r["time_ms"] for r in records),
               f"length_vs_{reference}": _stats(ratios),
               "collision_checks_mean": float(np.mean([r["checks"] for r in records]))}
        if name in C2G_ROWS:
            row["stage_ms"] = {stage: _stats(r["stages_ms"][stage] for r in records)
                               for stage in records[0]["stages_ms"]}
        summary[name] = row
    return summary


def _c2g_records(result, base: dict, checks: int, encode_ms: float) -> tuple[dict, dict]:
    t = result.timings_ms.as_dict()
    full = {**base, "success": result.success, "status": result.status.value, "planner": result.planner.value,
            "time_ms": t["total"], "timings_ms": t, "length_rad": result.length_rad if result.success else None,
            "checks": checks, "descent_reached_goal": result.descent_reached_goal,
            "stages_ms": {"encode": encode_ms, "descent": t["descent"], "validation": t["validate"],
                          "repair": t["repair"], "smooth": t["smooth"], "total": t["total"],
                          "total_with_encode": t["total"] + encode_ms}}
    pure_time = t["descent"] + t["validate"]
    reached = result.descent_reached_goal
    pure = {**full, "success": reached, "time_ms": pure_time,
            "length_rad": (result.length_rad if result.unsmoothed_length_rad is None
                           else result.unsmoothed_length_rad) if reached else None,
            "stages_ms": {"encode": encode_ms, "descent": t["descent"], "validation": t["validate"],
                          "total": pure_time, "total_with_encode": pure_time + encode_ms}}
    return pure, full


def run_paper_benchmark(options: PaperBenchmarkOptions, json_path: Path, md_path: Path | None = None,
                        plots_dir: Path | None = None, records_path: Path | None = None) -> int:
    """Run every row on the same problems; ``json_path`` gets the summary, ``records_path`` (if given) the whole
    report with every per-query record and the example trajectory."""
    problem_options = PlannerBenchmarkOptions(robot=options.robot, workspaces=options.workspaces,
                                              queries=options.queries, seed=options.seed, model_dir=options.model_dir)
    model_dir, runtime, seeds = load_benchmark_model(problem_options)
    sampled = tuple(n for n in SAMPLED_ROWS if n != "astar" or options.robot in queries.GRID_CELLS)
    rows: dict[str, list[dict]] = {name: [] for name in C2G_ROWS + sampled}
    encode_ms, prm_build_ms, example = [], [], None
    seconds = options.timeout_ms / 1e3
    for seed, scene, grid, problems in benchmark_workspaces(problem_options, runtime, seeds):
        encode_ms.append(scene.encode_ms)
        planner = Planner(scene, PlanOptions(timeout_ms=options.timeout_ms))
        roadmap = baselines.RoadmapPRM(scene, vertices=options.prm_vertices, seed=seed % 2**32)
        prm_build_ms.append(roadmap.build_ms)
        solvers = {name: baselines.make_baseline(name, scene, grid, roadmap) for name in sampled}
        for number, (start, goal) in enumerate(problems):
            base = {"workspace_seed": seed, "query": number, "start": start.tolist(), "goal": goal.tolist()}
            before = sum(scene.check_counts().values())
            result = planner.plan(start, goal)
            pure, full = _c2g_records(result, base, sum(scene.check_counts().values()) - before, scene.encode_ms)
            rows["c2g-pure-descent"].append(pure)
            rows["c2g"].append(full)
            paths = {"c2g": result.waypoints.tolist() if result.success else None}
            for name, solver in solvers.items():
                before = sum(scene.check_counts().values())
                began = time.perf_counter()
                path = solver.solve(start, goal, seconds)
                elapsed = (time.perf_counter() - began) * 1e3
                rows[name].append({**base, "success": path is not None, "time_ms": elapsed,
                                   "length_rad": None if path is None else path_length_rad(path),
                                   "checks": sum(scene.check_counts().values()) - before})
                paths[name] = None if path is None else np.asarray(path).tolist()
            length = rows[reference_row(options.robot)][-1]["length_rad"]
            if seed == seeds[0] and paths["c2g"] and length and (example is None or length > example["length"]):
                # The example trajectory: the first workspace's longest query by the reference planner.
                example = {"workspace_seed": seed, "query": number, "start": start.tolist(), "goal": goal.tolist(),
                           "paths": paths, "length": length}
        if seed == seeds[0] and example is not None and grid is not None and options.robot == "planar2":
            example["grid"] = {"shape": list(grid.graph.grid_shape),
                               "configurations": grid.graph.configurations.tolist(),
                               "free": grid.graph.free.tolist()}
    reference = reference_row(options.robot)
    report = {"benchmark": "paper", "created_utc": utc_now(), "machine": machine_info(), "robot": options.robot,
              "model": recorded_path(model_dir) if runtime else None,
              "options": {"workspaces": options.workspaces, "queries": options.queries, "seed": options.seed,
                          "timeout_ms": options.timeout_ms, "prm_vertices": options.prm_vertices,
                          "min_l1_rad": query_min_l1_rad(options.robot),
                          "grid_cells": queries.GRID_CELLS.get(options.robot)},
              "length_reference": reference,
              "encode_ms": _stats(encode_ms), "prm_build_ms": {**_stats(prm_build_ms), "per_workspace": prm_build_ms},
              "summary": summarise(rows, reference), "records": rows, "workspace_seeds": seeds,
              "example": None if example is None else {k: v for k, v in example.items() if k != "grid"}}
    table = markdown_table(report)
    print(table)
    write_reports(report, json_path, records_path)
    if md_path is not None:
        md_path.parent.mkdir(parents=True, exist_ok=True)
        md_path.write_text(table)
        print(f"wrote {md_path}")
    if plots_dir is not None:
        for path in write_plots(report, example, load_robot(options.robot), plots_dir):
            print(f"wrote {path}")
    return 0


def _ms(stats: dict | None, key: str = "mean") -> str:
    return "-" if stats is None else f"{stats[key]:.1f}"


def markdown_table(report: dict) -> str:
    """The results table (times ms; lengths normalised per query by the reference row) and the c2g stages."""
    o, ref = report["options"], report["length_reference"]
    lines = [f"**{report['robot']}**: {o['workspaces']} unseen workspaces x {o['queries']} queries "
             f"(min L1 {np.degrees(o['min_l1_rad']):.0f} deg), timeout {o['timeout_ms']:.0f} ms, seed {o['seed']}; "
             f"lengths normalised per query by {ROW_LABELS[ref]}.", "",
             f"| planner | success | time mean (std) ms | median ms | p95 ms | length / {ROW_LABELS[ref]} mean (std) "
             "| collision checks / query |", "|---|---|---|---|---|---|---|"]
    for name, s in report["summary"].items():
        t, length = s["time_ms"], s[f"length_vs_{ref}"]
        length_text = "-" if length is None else f"{length['mean']:.3f} ({length['std']:.3f})"
        lines.append(f"| {ROW_LABELS[name]} | {s['success_rate']:.1%} | {t['mean']:.1f} ({t['std']:.1f}) | "
                     f"{t['median']:.1f} | {t['p95']:.1f} | {length_text} | {s['collision_checks_mean']:.0f} |")
    lines += ["", "c2g stages (ms; encode once per workspace, cached by the service; total excludes encode):", "",
              "| row | encode | descent | validation | repair | smooth | total | total + encode |",
              "|---|---|---|---|---|---|---|---|"]
    for name in C2G_ROWS:
        stages = report["summary"][name]["stage_ms"]
        cells = [f"{_ms(stages.get(k))} ({_ms(stages.get(k), 'p95')})" if stages.get(k) else "-"
                 for k in ("encode", "descent", "validation", "repair", "smooth", "total", "total_with_encode")]
        lines.append(f"| {ROW_LABELS[name]} | " + " | ".join(cells) + " |")
    lines += ["", "(stage cells: mean (p95)). PRM roadmap build per workspace, not in the PRM times: median "
              f"{report['prm_build_ms']['median']:.0f} ms ({o['prm_vertices']} vertices).", ""]
    return "\n".join(lines)


def write_plots(report: dict, example: dict | None, robot, plots_dir: Path) -> list[Path]:
    """``paper-<robot>-times.png`` (box plots of per-query time per row, log scale) and
    ``paper-<robot>-trajectory.png`` (the first workspace's longest query: C-space for planar2, joint angles and
    end-effector path otherwise)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plots_dir.mkdir(parents=True, exist_ok=True)
    name, written = report["robot"], []
    figure, axes = plt.subplots(figsize=(7, 3.6), dpi=90)
    rows = list(report["records"])
    axes.boxplot([[max(r["time_ms"], 1e-3) for r in report["records"][n]] for n in rows], whis=(5, 95),
                 showfliers=False)
    axes.set_xticks(range(1, len(rows) + 1), [ROW_LABELS[n].replace(" (/plan)", "") for n in rows], rotation=30,
                    ha="right", fontsize=8)
    axes.set_yscale("log")
    axes.set_ylabel("planning time per query (ms)")
    axes.set_title(f"{name}: {report['options']['workspaces']} x {report['options']['queries']} queries "
                   "(whiskers 5-95 %)", fontsize=9)
    figure.tight_layout()
    written.append(plots_dir / f"paper-{name}-times.png")
    figure.savefig(written[-1])
    plt.close(figure)
    if example is None:
        return written
    shown = [n for n in ("c2g", "astar", "rrt-smooth", "rrt", "prm-smooth") if example["paths"].get(n)]
    if name == "planar2":
        figure, axes = plt.subplots(figsize=(4.6, 4.4), dpi=90)
        grid = example.get("grid")
        if grid:
            q, free = np.asarray(grid["configurations"]), np.asarray(grid["free"])
            axes.scatter(np.degrees(q[~free, 0]), np.degrees(q[~free, 1]), s=1.5, c="0.6", marker="s", lw=0)
        styles = {"c2g": ("-", 3.0, 5), "astar": ("--", 1.5, 4), "rrt-smooth": ("-", 1.2, 3), "rrt": (":", 1.2, 2),
                  "prm-smooth": ("-.", 1.2, 3)}
        for n in shown:
            path = np.degrees(_wrap(_densify(np.asarray(example["paths"][n]), 30)))
            style, width, order = styles[n]
            axes.plot(path[:, 0], path[:, 1], ls=style, lw=width, zorder=order,
                      label=ROW_LABELS[n].replace(" (/plan)", ""))
        start, goal = np.degrees(example["start"]), np.degrees(example["goal"])
        axes.plot(*start, "go", ms=6, label="start")
        axes.plot(*goal, "r*", ms=9, label="goal")
        axes.set_xlabel("joint 1 (deg)")
        axes.set_ylabel("joint 2 (deg)")
        axes.set_title(f"planar2 C-space, query {example['query']} (grey: colliding cells; lines break at ±180°)",
                       fontsize=8)
        axes.set_xlim(-180, 180)
        axes.set_ylim(-180, 180)
        axes.legend(fontsize=7, loc="best")
    else:
        figure = plt.figure(figsize=(9, 3.8), dpi=90)
        joints = figure.add_subplot(1, 2, 1)
        space = figure.add_subplot(1, 2, 2, projection="3d")
        for index, n in enumerate(shown):
            path = np.asarray(example["paths"][n])
            s = np.linspace(0, 1, len(path))
            for j in range(path.shape[1]):
                joints.plot(s, np.degrees(path[:, j]), color=f"C{j}", ls=("-", "--", ":", "-.")[index % 4], lw=1,
                            label=f"{ROW_LABELS[n].replace(' (/plan)', '')}" if j == 0 else None)
            dense = _densify(path, 20)
            tip = robot.chain.link_poses(dense)[:, -1, :3, 3]
            space.plot(tip[:, 0], tip[:, 1], tip[:, 2], lw=1, label=ROW_LABELS[n].replace(" (/plan)", ""))
        joints.set_xlabel("path fraction (waypoint index / count)")
        joints.set_ylabel("joint angle (deg; colour = joint)")
        joints.legend(fontsize=7)
        space.set_title("end-effector path (m, FK)", fontsize=9)
        space.legend(fontsize=7)
        figure.suptitle(f"{name}: example query {example['query']} (workspace seed {example['workspace_seed']})",
                         fontsize=9)
    figure.tight_layout()
    written.append(plots_dir / f"paper-{name}-trajectory.png")
    figure.savefig(written[-1])
    plt.close(figure)
    return written


def _wrap(path: np.ndarray) -> np.ndarray:
    """Angles into [-π, π) with NaN rows inserted where a joint jumps across the seam (so lines break)."""
    wrapped = (path + np.pi) % (2 * np.pi) - np.pi
    out = [wrapped[0]]
    for a, b in itertools.pairwise(wrapped):
        if np.any(np.abs(b - a) > np.pi):
            out.append(np.full_like(b, np.nan))
        out.append(b)
    return np.asarray(out)


def _densify(path: np.ndarray, per_edge: int) -> np.ndarray:
    steps = np.linspace(0, 1, per_edge, endpoint=False)[:, None]
    pieces = [a + steps * (b - a) for a, b in itertools.pairwise(path)]
    return np.concatenate(pieces + [path[-1:]])
