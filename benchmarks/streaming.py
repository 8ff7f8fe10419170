"""``c2g-bench stream``: how soon a controller can start, and what streaming costs.

On the planner benchmark's problems (unseen scenes, the same seeds and queries as ``c2g-bench planner``), per scene
family: ``plan_streamed`` (``service.planner.streaming``) with time parameterisation, timed from the call to the
first chunk handed on (``first_chunk_ms``) and to its return (``total_ms``: every chunk sent, the last one timed);
the first chunk's share of the whole; how often the chunks reach the goal; the motion's duration; the joins that
carried the velocity and those at rest; and what a controller that starts at the first chunk (the motion clock of
``plan_streamed``: wall time since it went out) would have had to do: stop at an at-rest join (``stopped``) and wait
there for a chunk sent after the motion so far ended (``waited_s``), and come to rest anywhere before the end
(``at_rest_mid_motion``: a join at rest, or a corner of a chunk timed at its waypoints that no later chunk
replaced). Beside it, on the same problems, ``Planner.plan`` with ``time_parameterize`` (the whole trajectory in
one answer, as ``POST /plan`` gives it): its time is what a controller would otherwise wait before moving, and
its time parameterisation stage (``whole_time_parameterize_ms``) what TOPP-RA and the spline's check cost in it.
Targets (issue 21): gen3 first chunk p50 ≤ 20 ms on random scenes, ≤ 25 % of the whole plan on the hard families.
"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path

import numpy as np

from benchmarks.planner import PlannerBenchmarkOptions, benchmark_workspaces, load_benchmark_model
from benchmarks.report import machine_info, utc_now, write_report
from service.planner import Planner, PlanOptions
from service.planner.streaming import Join, StreamOptions, executed, plan_streamed
from service.planner.timing import warm_up as timing_warm_up

TARGET_FIRST_CHUNK_MS = 20.0
TARGET_SHARE = 0.25


def _percentiles(values: list[float]) -> dict | None:
    if not values:
        return None
    array = np.asarray(values, dtype=float)
    return {"p50": float(np.median(array)), "p95": float(np.percentile(array, 95)), "mean": float(array.mean()),
            "n": len(values)}


def _waited_s(chunks) -> float:
    """How long a controller that starts at the first chunk waits at at-rest joins: a chunk handed on after the
    motion before it ended (s, on plan_streamed's motion clock)."""
    first_ms = chunks[0].sent_after_ms
    waited, end = 0.0, chunks[0].trajectory.duration_s
    for chunk in chunks[1:]:
        sent_s = (chunk.sent_after_ms - first_ms) / 1e3 - waited
        if chunk.join == Join.AT_REST:
            waited += max(0.0, sent_s - end)
        end = chunk.trajectory.duration_s
    return waited


def _rests_mid_motion(chunks) -> int:
    """How many times the motion the chunks make together (``executed``, as a controller runs it) comes to rest
    before its end: samples after the start and before the end with every joint at zero velocity (a join at rest,
    or a corner of a chunk timed at its waypoints that no later chunk replaced)."""
    if not chunks:
        return 0
    velocities = executed(chunks).velocities_rad_s[1:-1]
    return int(np.sum(np.all(np.abs(velocities) <= 1e-12, axis=1)))


def _query(scene, start, goal, options: PlanOptions, stream: StreamOptions) -> dict:
    began = time.perf_counter()
    streamed = plan_streamed(scene, options, start, goal, stream=stream)
    total_ms = (time.perf_counter() - began) * 1e3
    began = time.perf_counter()
    whole = Planner(scene, options).plan(start, goal)
    whole_ms = (time.perf_counter() - began) * 1e3
    first = streamed.first_chunk_ms
    return {"status": str(streamed.result.status), "reached_goal": streamed.reached_goal, "first_chunk_ms": first,
            "total_ms": total_ms, "share": None if first is None else first / total_ms,
            "chunks": len(streamed.chunks), "motion_s": streamed.duration_s,
            "planner": str(streamed.result.planner), "whole_status": str(whole.status), "whole_ms": whole_ms,
            "whole_motion_s": whole.trajectory.duration_s if whole.trajectory is not None else None,
            "whole_time_parameterize_ms": whole.timings_ms.time_parameterize,
            "velocity_joins": streamed.velocity_joins, "rest_joins": streamed.rest_joins,
            "waited_s": _waited_s(streamed.chunks) if streamed.chunks else 0.0,
            "rests_mid_motion": _rests_mid_motion(streamed.chunks),
            "fallbacks": [c.fallback for c in streamed.chunks if c.fallback]}


def summarise(records: list[dict]) -> dict:
    firsts = [r["first_chunk_ms"] for r in records if r["first_chunk_ms"] is not None]
    shares = [r["share"] for r in records if r["share"] is not None]
    reached_shares = [r["share"] for r in records if r["share"] is not None and r["reached_goal"]]
    return {"queries": len(records), "reached_goal": float(np.mean([r["reached_goal"] for r in records])),
            "whole_success": float(np.mean([r["whole_status"] == "success" for r in records])),
            "with_a_chunk": len(firsts), "first_chunk_ms": _percentiles(firsts), "share_of_total": _percentiles(shares),
            "share_of_total_reached": _percentiles(reached_shares),
            "total_ms": _percentiles([r["total_ms"] for r in records]),
            "whole_plan_ms": _percentiles([r["whole_ms"] for r in records]),
            "whole_time_parameterize_ms": _percentiles([r["whole_time_parameterize_ms"] for r in records
                                                        if r["whole_time_parameterize_ms"] is not None]),
            "chunks": _percentiles([r["chunks"] for r in records if r["chunks"]]),
            "motion_s": _percentiles([r["motion_s"] for r in records if r["reached_goal"]]),
            "whole_motion_s": _percentiles([r["whole_motion_s"] for r in records if r["whole_motion_s"]]),
            "motion_ratio": _percentiles([r["motion_s"] / r["whole_motion_s"] for r in records
                                          if r["reached_goal"] and r["whole_motion_s"]]),
            "velocity_joins": int(sum(r["velocity_joins"] for r in records)),
            "rest_joins": int(sum(r["rest_joins"] for r in records)),
            "stopped": float(np.mean([r["rest_joins"] > 0 for r in records if r["chunks"]] or [0.0])),
            "waited": float(np.mean([r["waited_s"] > 0 for r in records if r["chunks"]] or [0.0])),
            "at_rest_mid_motion": float(np.mean([r["rests_mid_motion"] > 0 for r in records if r["chunks"]] or [0.0])),
            "waited_s": _percentiles([r["waited_s"] for r in records if r["waited_s"] > 0]),
            "fallbacks": dict(Counter(f for r in records for f in r["fallbacks"]))}


def run(robot: str, families: tuple[str, ...], workspaces: int, queries: int, seed: int, timeout_ms: float,
        first_descent_ms: float, first_descent_steps: int | None, json_path: Path, joins: str = "velocity",
        slow_approach: bool = True) -> dict:
    """Run every family; print one line each and write the report (summaries only) to ``json_path``."""
    options = PlannerBenchmarkOptions(robot, workspaces, queries, seed, timeout_ms)
    _, runtime, seeds = load_benchmark_model(options)
    timing_warm_up()
    plan_options = PlanOptions(timeout_ms=timeout_ms, time_parameterize=True, joins=joins)
    stream = StreamOptions(first_descent_ms=first_descent_ms, first_descent_steps=first_descent_steps,
                           slow_approach=slow_approach)
    report = {"benchmark": "stream", "robot": robot, "created": utc_now(), "machine": machine_info(),
              "settings": {"workspaces": workspaces, "queries": queries, "seed": seed, "timeout_ms": timeout_ms,
                           "first_descent_ms": first_descent_ms, "first_descent_steps": first_descent_steps,
                           "lookahead_s": stream.lookahead_s, "joins": joins,
                           "carry_velocity": joins == Join.VELOCITY,
                           "switch_lead_s": stream.switch_lead_s, "slow_approach": slow_approach},
              "targets": {"first_chunk_p50_ms_random": TARGET_FIRST_CHUNK_MS, "share_p50_hard": TARGET_SHARE},
              "families": {}}
    for family in families:
        records = [_query(scene, start, goal, plan_options, stream)
                   for _, scene, _, pairs in benchmark_workspaces(options, runtime, seeds, family)
                   for start, goal in pairs]
        summary = summarise(records)
        report["families"][family] = summary
        first, share = summary["first_chunk_ms"] or {}, summary["share_of_total"] or {}
        reached_share = summary["share_of_total_reached"] or {}
        timing = summary["whole_time_parameterize_ms"] or {}
        print(f"{robot} {family}: {summary['queries']} queries, reached {summary['reached_goal']:.1%} (whole plan "
              f"{summary['whole_success']:.1%}); first chunk p50 {first.get('p50', float('nan')):.1f} ms "
              f"(p95 {first.get('p95', float('nan')):.1f}), share of total p50 {share.get('p50', float('nan')):.1%} "
              f"(reached: {reached_share.get('p50', float('nan')):.1%}); "
              f"total p50 {summary['total_ms']['p50']:.1f} ms; whole plan p50 {summary['whole_plan_ms']['p50']:.1f} "
              f"ms (its time parameterisation p50 {timing.get('p50', float('nan')):.1f} ms); motion / whole p50 "
              f"{(summary['motion_ratio'] or {}).get('p50', float('nan')):.3f}; joins "
              f"{summary['velocity_joins']} velocity, {summary['rest_joins']} at rest; stopped "
              f"{summary['stopped']:.0%}, waited {summary['waited']:.0%}; at rest mid-motion "
              f"{summary['at_rest_mid_motion']:.0%}")
    write_report(report, json_path)
    return report
