"""Foundation benchmark: FK, fast-checker and FCL throughput; fast-vs-FCL agreement.

Throughput is configurations per second on one core, best of three timed repeats. Agreement: on W
random workspaces x C random configurations per robot, in both obstacle models (the scene's exact
primitives, and its sampled point cloud as spheres), count configurations the fast checker calls free
that FCL calls colliding (must be 0) and FCL-free ones it calls colliding (target <= 5%).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from benchmarks.report import machine_info, utc_now, write_report
from service import __version__
from service.collision import FastCollisionChecker, FCLCollisionChecker
from service.robots import RobotModel, load_robot
from service.scenes import random_workspace
from service.workspace import Workspace

GEN3_TARGETS = {"fast_checker_configs_per_s": 100_000, "fcl_configs_per_s": 5_000}
FALSE_COLLIDING_TARGET = 0.05


@dataclass(frozen=True)
class FoundationBenchmarkOptions:
    robots: tuple[str, ...] = ("planar2", "arm3", "gen3")
    workspaces: int = 20
    configs_per_workspace: int = 10_000
    seed: int = 0
    throughput_batch: int = 10_000
    fcl_throughput_batch: int = 2_000


def _best_rate(function, count: int, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return count / best


def _throughput(robot: RobotModel, options: FoundationBenchmarkOptions) -> dict:
    rng = np.random.default_rng(options.seed)
    q = robot.sample_configurations(rng, options.throughput_batch)
    workspace = random_workspace(robot.name, options.seed)
    start = time.perf_counter()
    fast = FastCollisionChecker(robot, workspace)
    build_s = time.perf_counter() - start
    exact = FCLCollisionChecker(robot, workspace)
    q_fcl = q[: options.fcl_throughput_batch]
    fk = _best_rate(lambda: robot.chain.link_frames(q), len(q))
    fast_rate = _best_rate(lambda: fast.check_validated(q), len(q))
    fcl_rate = _best_rate(lambda: exact.check_validated(q_fcl), len(q_fcl), repeats=2)
    return {"fk_configs_per_s": fk, "fast_checker_configs_per_s": fast_rate, "fcl_configs_per_s": fcl_rate,
            "fast_over_fcl": fast_rate / fcl_rate, "fast_checker_build_s": build_s,
            "fast_checker_spheres": len(fast.spheres.radii_m), "grid_shape": list(fast.grid.shape)}


def _agreement(robot: RobotModel, options: FoundationBenchmarkOptions, obstacle_model: str) -> dict:
    rng = np.random.default_rng(options.seed + 1)
    false_free = false_colliding = fcl_free = fcl_colliding = 0
    for index in tqdm(range(options.workspaces), desc=f"{robot.name} {obstacle_model}", leave=False):
        workspace = random_workspace(robot.name, options.seed + 1000 + index)
        if obstacle_model == "points":
            workspace = Workspace.from_points(workspace.points_m, dim=workspace.dim)
        q = robot.sample_configurations(rng, options.configs_per_workspace)
        truth = FCLCollisionChecker(robot, workspace).check_validated(q)
        verdict = FastCollisionChecker(robot, workspace).check_validated(q)
        false_free += int((~verdict & truth).sum())
        false_colliding += int((verdict & ~truth).sum())
        fcl_free += int((~truth).sum())
        fcl_colliding += int(truth.sum())
    rate = false_colliding / max(fcl_free, 1)
    return {"workspaces": options.workspaces, "configs_per_workspace": options.configs_per_workspace,
            "fcl_free": fcl_free, "fcl_colliding": fcl_colliding, "fast_false_free": false_free,
            "fast_false_colliding": false_colliding, "false_colliding_rate": rate,
            "conservative": false_free == 0, "meets_false_colliding_target": rate <= FALSE_COLLIDING_TARGET}


def run_foundation_benchmark(options: FoundationBenchmarkOptions, json_path: str | Path) -> int:
    """Run, print a summary and write JSON; exit status 1 if the fast checker was ever not conservative."""
    results = {"benchmark": "foundation", "c2g_version": __version__, "options": asdict(options),
               "machine": machine_info(),
               "started": utc_now(), "robots": {}}
    for name in options.robots:
        robot = load_robot(name)
        entry = _throughput(robot, options)
        entry["agreement"] = {model: _agreement(robot, options, model) for model in ("primitives", "points")}
        results["robots"][name] = entry
        print(f"{name:8s} FK {entry['fk_configs_per_s']:>10,.0f}/s  fast {entry['fast_checker_configs_per_s']:>9,.0f}/s"
              f"  FCL {entry['fcl_configs_per_s']:>7,.0f}/s  (fast/FCL {entry['fast_over_fcl']:.1f}x)"
              f"  grid build {entry['fast_checker_build_s'] * 1000:.0f} ms")
        for model, agreement in entry["agreement"].items():
            print(f"{'':8s} {model:10s} false free {agreement['fast_false_free']} of {agreement['fcl_colliding']}"
                  f" FCL-colliding; false colliding {agreement['false_colliding_rate']:.2%} of"
                  f" {agreement['fcl_free']} FCL-free")
    if "gen3" in results["robots"]:
        gen3 = results["robots"]["gen3"]
        results["gen3_targets"] = {key: {"target": target, "measured": gen3[key], "met": gen3[key] >= target}
                                   for key, target in GEN3_TARGETS.items()}
        for key, check in results["gen3_targets"].items():
            print(f"gen3 {key}: {check['measured']:,.0f} (target >= {check['target']:,}) "
                  f"{'met' if check['met'] else 'MISSED'}")
    write_report(results, json_path)
    conservative = all(a["conservative"] for r in results["robots"].values() for a in r["agreement"].values())
    return 0 if conservative else 1
