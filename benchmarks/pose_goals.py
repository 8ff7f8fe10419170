"""``c2g-bench pose-goals``: planning to end-effector poses that are known to be reachable.

Per unseen random scene of the planner benchmark: queries whose goal pose is the forward kinematics (link pose,
orientation included for robots with 6+ joints) of an FCL-free configuration, from an FCL-free start at least the
benchmark's distance away. Each is solved as the service does (``service.planner.pose_goal``: batched IK, FCL-free
distinct solutions, then ``Planner.plan(goals=...)`` ranked by the learned cost-to-go), IK within the deadline.
Reported: planned share (target ≥ 95 % on gen3), statuses, IK and total time, the goal-set size, and how the
learned ranking compares with taking the IK solution nearest the start in joint space (path length).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from benchmarks.planner import PlannerBenchmarkOptions, benchmark_workspaces, load_benchmark_model
from benchmarks.report import machine_info, utc_now, write_report
from benchmarks.streaming import _percentiles
from service.planner import Planner, PlanOptions
from service.planner.cost_functions import wrapped_difference
from service.planner.pose_goal import pose_goal_set
from service.robots.inverse_kinematics import PoseTarget, link_pose

TARGET_PLANNED = 0.95


def _pose_query(scene, start: np.ndarray, goal: np.ndarray, timeout_ms: float, nearest_too: bool) -> dict:
    robot = scene.robot
    link = robot.link_names[-1]
    position, quaternion = link_pose(robot, goal, link)
    target = PoseTarget(link, tuple(position), tuple(quaternion) if robot.dof >= 6 else None, 1e-3, 1e-2)
    began = time.perf_counter()
    goals = pose_goal_set(scene, target, start)
    ik_ms = (time.perf_counter() - began) * 1e3
    record = {"goals": len(goals.configurations), "converged": goals.converged, "ik_ms": ik_ms}
    if not len(goals.configurations):
        status = "goal_in_collision" if goals.converged else "pose_unreachable"
        return {**record, "status": status, "total_ms": ik_ms, "length_rad": None, "nearest_length_rad": None}
    options = PlanOptions(timeout_ms=max(timeout_ms - ik_ms, 1e-3))
    result = Planner(scene, options).plan(start, goals=goals.configurations)
    record.update(status=str(result.status), total_ms=(time.perf_counter() - began) * 1e3,
                  length_rad=result.length_rad if result.success else None, rank=result.goal_index,
                  nearest_length_rad=None)
    if nearest_too:  # the IK solution nearest the start in joint space, planned alone
        distance = np.linalg.norm(wrapped_difference(start, goals.configurations, robot.continuous_joints), axis=1)
        nearest = Planner(scene, replace(options, timeout_ms=timeout_ms)).plan(
            start, goals.configurations[int(np.argmin(distance))])
        record["nearest_length_rad"] = nearest.length_rad if nearest.success else None
    return record


def summarise(records: list[dict]) -> dict:
    statuses = sorted({r["status"] for r in records})
    paired = [(r["length_rad"], r["nearest_length_rad"]) for r in records
              if r["length_rad"] is not None and r["nearest_length_rad"] is not None]
    return {"queries": len(records), "planned": float(np.mean([r["status"] == "success" for r in records])),
            "statuses": {s: sum(r["status"] == s for r in records) for s in statuses},
            "ik_ms": _percentiles([r["ik_ms"] for r in records]),
            "total_ms": _percentiles([r["total_ms"] for r in records]),
            "goal_set_size": _percentiles([r["goals"] for r in records]),
            "length_learned_over_nearest": _percentiles([a / b for a, b in paired if b > 0])}


def run(robot: str, workspaces: int, queries: int, seed: int, timeout_ms: float, nearest: bool,
        json_path: Path) -> dict:
    """Run the queries; print the figures and write the report (summary only) to ``json_path``."""
    options = PlannerBenchmarkOptions(robot, workspaces, queries, seed, timeout_ms)
    _, runtime, seeds = load_benchmark_model(options)
    records = [_pose_query(scene, start, goal, timeout_ms, nearest)
               for _, scene, _, pairs in benchmark_workspaces(options, runtime, seeds) for start, goal in pairs]
    summary = summarise(records)
    report = {"benchmark": "pose-goals", "robot": robot, "created": utc_now(), "machine": machine_info(),
              "settings": {"workspaces": workspaces, "queries": queries, "seed": seed, "timeout_ms": timeout_ms,
                           "position_tolerance_m": 1e-3, "orientation_tolerance_rad": 1e-2},
              "target_planned": TARGET_PLANNED, **summary}
    ratio = summary["length_learned_over_nearest"]
    print(f"{robot} pose goals: {summary['queries']} queries, planned {summary['planned']:.1%} "
          f"(target {TARGET_PLANNED:.0%}); statuses {summary['statuses']}; IK p50 {summary['ik_ms']['p50']:.1f} ms, "
          f"total p50 {summary['total_ms']['p50']:.1f} ms (p95 {summary['total_ms']['p95']:.1f}); goal set p50 "
          f"{summary['goal_set_size']['p50']:.0f}" + (f"; length learned / nearest p50 {ratio['p50']:.3f}"
                                                     if ratio else ""))
    write_report(report, json_path)
    return report
