"""``c2g-bench robot-check``: is a registered robot's collision model sound and how much does it give up?

For robot NAME of the model stores:
- soundness: over ``configurations`` random configurations (a third with no obstacles, the rest spread over random
  scenes of the robot), how many the fast checker calls free that FCL on the meshes calls colliding (must be 0),
  and its false-colliding share (FCL-free configurations it calls colliding);
- the free share of C-space with no obstacles under each checker;
- planning: RRT-Connect alone (no model) on ``problems`` random problems (FCL-free start and goal in random scenes),
  its success rate and time, and how many returned paths collide under FCL, checked every 0.01 rad.
Prints the figures and writes them as JSON.
"""

from __future__ import annotations

import itertools
import json
import time
from pathlib import Path

import numpy as np

DENSE_STEP_RAD = 0.01


def dense_configurations(path: np.ndarray) -> np.ndarray:
    """Path (T, dof) -> configurations every DENSE_STEP_RAD (max-norm) along its edges."""
    rows = [path[:1]]
    for a, b in itertools.pairwise(path):
        steps = max(int(np.ceil(np.abs(b - a).max() / DENSE_STEP_RAD)), 1)
        rows.append(a + (b - a) * (np.arange(1, steps + 1) / steps)[:, None])
    return np.concatenate(rows)


def soundness(robot, configurations: int, scenes: int, seed: int) -> dict:
    """Fast vs FCL over random configurations (see the module docstring)."""
    from service.collision.fast_checker import FastCollisionChecker
    from service.collision.fcl_checker import FCLCollisionChecker
    from service.scenes import random_workspace
    from service.workspace import Workspace

    rng = np.random.default_rng(seed)
    empty = Workspace.from_points(np.full((1, robot.workspace_dim), 50.0), dim=robot.workspace_dim)
    groups = [(empty, configurations // 3)] + [(random_workspace(robot.name, seed + k), 0) for k in range(scenes)]
    rest = configurations - configurations // 3
    groups = [groups[0]] + [(w, rest // scenes + (k < rest % scenes)) for k, (w, _) in enumerate(groups[1:])]
    out = {"configurations": 0, "fast_free_fcl_colliding": 0, "fcl_free": 0, "fast_colliding_fcl_free": 0,
           "fast_us_per_configuration": 0.0, "fcl_us_per_configuration": 0.0}
    for index, (workspace, count) in enumerate(groups):
        q = robot.sample_configurations(rng, count)
        fast_checker, exact_checker = FastCollisionChecker(robot, workspace), FCLCollisionChecker(robot, workspace)
        began = time.perf_counter()
        fast = fast_checker.check(q)
        fast_s = time.perf_counter() - began
        began = time.perf_counter()
        exact = exact_checker.check(q)
        exact_s = time.perf_counter() - began
        out["configurations"] += count
        out["fast_free_fcl_colliding"] += int((~fast & exact).sum())
        out["fcl_free"] += int((~exact).sum())
        out["fast_colliding_fcl_free"] += int((fast & ~exact).sum())
        out["fast_us_per_configuration"] += fast_s * 1e6
        out["fcl_us_per_configuration"] += exact_s * 1e6
        if index == 0:
            out["free_share_no_obstacles"] = {"fast": float(1 - fast.mean()), "fcl": float(1 - exact.mean())}
    for key in ("fast_us_per_configuration", "fcl_us_per_configuration"):
        out[key] = round(out[key] / out["configurations"], 2)
    out["false_colliding_share"] = out["fast_colliding_fcl_free"] / max(out["fcl_free"], 1)
    return out


def planning(robot, problems: int, timeout_ms: float, seed: int) -> dict:
    """RRT-Connect alone on random problems; FCL checks every returned path densely."""
    from service.collision.fcl_checker import FCLCollisionChecker
    from service.planner import PlanOptions
    from service.planner.planner import plan
    from service.scenes import random_workspace

    rng = np.random.default_rng(seed)
    successes, colliding, times_ms = 0, 0, []
    for k in range(problems):
        workspace = random_workspace(robot.name, seed + 1000 + k)
        exact = FCLCollisionChecker(robot, workspace)
        q = robot.sample_configurations(rng, 200)
        free = q[~exact.check(q)]
        if len(free) < 2:
            continue
        began = time.perf_counter()
        result = plan(robot, workspace, free[0], free[1], options=PlanOptions(timeout_ms=timeout_ms, use_model=False))
        times_ms.append((time.perf_counter() - began) * 1e3)
        if result.status == "success":
            successes += 1
            colliding += bool(exact.check(dense_configurations(np.asarray(result.waypoints))).any())
    return {"problems": len(times_ms), "successes": successes, "colliding_paths": colliding,
            "timeout_ms": timeout_ms, "median_ms": float(np.median(times_ms)) if times_ms else None}


def run(name: str, configurations: int, scenes: int, problems: int, timeout_ms: float, seed: int,
        json_path: Path) -> dict:
    from service.robots import load_robot

    robot = load_robot(name)
    covers = [c for c in robot.sphere_covers if c is not None]
    report = {"robot": name, "dof": robot.dof, "seed": seed,
              "cover_spheres": sum(len(c.radii_m) for c in covers),
              "cover_overshoot_max_m": max((c.overshoot_m for c in covers), default=0.0),
              "soundness": soundness(robot, configurations, scenes, seed),
              "rrtconnect": planning(robot, problems, timeout_ms, seed)}
    sound, rrt = report["soundness"], report["rrtconnect"]
    print(f"{name}: {report['cover_spheres']} cover spheres (overshoot <= {report['cover_overshoot_max_m'] * 1e3:.1f} "
          f"mm); fast free but FCL colliding: {sound['fast_free_fcl_colliding']} of {sound['configurations']}; "
          f"false colliding {sound['false_colliding_share']:.1%} of FCL-free; free share with no obstacles: fast "
          f"{sound['free_share_no_obstacles']['fast']:.1%}, FCL {sound['free_share_no_obstacles']['fcl']:.1%}; "
          f"{sound['fast_us_per_configuration']:.0f} vs {sound['fcl_us_per_configuration']:.0f} us per check")
    print(f"{name}: RRT-Connect {rrt['successes']}/{rrt['problems']} solved (median {rrt['median_ms']:.0f} ms, "
          f"timeout {timeout_ms:.0f} ms), {rrt['colliding_paths']} returned paths colliding under FCL")
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(report, indent=2) + "\n")
    return report
