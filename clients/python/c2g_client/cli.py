"""``c2g-client``: ``plan --robot R --demo`` (a random scene and query, summarised), ``bench`` (load test) and
``follow`` (a random scene's query streamed as a trajectory and followed as a controller would)."""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import sys
import time
from collections.abc import Sequence

from c2g_client.bench import format_report, run_benchmark
from c2g_client.client import C2GClient
from c2g_client.demo import random_configuration, random_obstacles
from c2g_client.errors import C2GAPIError
from c2g_client.follow import follow as follow_stream
from c2g_client.follow import trajectory_request

DEMO_TRIES = 30


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="c2g-client", description="Client of the c2g motion-planning service.")
    parser.add_argument("--url", default=os.environ.get("C2G_URL", "http://127.0.0.1:8000"),
                        help="service base URL (env C2G_URL)")
    parser.add_argument("--api-key", default=os.environ.get("C2G_API_KEY") or None, help="env C2G_API_KEY")
    # the same two flags after the subcommand too; SUPPRESS keeps the value given before it when they are absent
    connection = argparse.ArgumentParser(add_help=False)
    connection.add_argument("--url", default=argparse.SUPPRESS, help="service base URL (env C2G_URL)")
    connection.add_argument("--api-key", default=argparse.SUPPRESS, help="env C2G_API_KEY")
    commands = parser.add_subparsers(dest="command", required=True)
    plan = commands.add_parser("plan", help="plan one query", parents=[connection])
    plan.add_argument("--robot", required=True)
    plan.add_argument("--demo", action="store_true", required=True,
                      help="a random scene and random start/goal (retried until both are free)")
    plan.add_argument("--seed", type=int, default=0)
    plan.add_argument("--timeout-ms", type=float, default=1000.0)
    plan.add_argument("--json", action="store_true", help="print the full result as JSON")
    bench = commands.add_parser("bench", help="warm-cache /plan latency and throughput", parents=[connection])
    bench.add_argument("--robot", default="gen3")
    bench.add_argument("--clients", type=int, nargs="+", default=[1, 4, 8])
    bench.add_argument("--duration-s", type=float, default=10.0, help="per concurrency level")
    bench.add_argument("--queries", type=int, default=50, help="distinct successful queries cycled through")
    bench.add_argument("--timeout-ms", type=float, default=1000.0)
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--inline", action="store_true",
                       help="send the obstacles with every plan instead of the workspace id (needed with "
                            "C2G_WORKERS > 1 unless C2G_REDIS_URL shares the workspaces)")
    bench.add_argument("--urls", help="several base URLs joined by ',' (replicas): client k sends to URL k mod n; "
                       "the workspace is created on the first (overrides --url)")
    bench.add_argument("--pause-s", type=float, default=0.0,
                       help="pause between a client's requests (a soak test at a set rate, e.g. for memory)")
    bench.add_argument("--memory-interval-s", type=float, default=1.0, help="RSS sampling period")
    bench.add_argument("--json-out", help="write the report as JSON here")
    follow = commands.add_parser("follow", help="stream a trajectory for a random scene's query and follow it at a "
                                 "fixed control rate, reporting any wait", parents=[connection])
    follow.add_argument("--robot", required=True)
    follow.add_argument("--seed", type=int, default=0, help="the random scene (POST /scenes/random)")
    follow.add_argument("--rate-hz", type=float, default=100.0, help="control rate")
    follow.add_argument("--speedup", type=float, default=1.0, help="run the motion clock this much faster")
    follow.add_argument("--timeout-ms", type=float, default=1000.0)
    follow.add_argument("--velocity-scaling", type=float, default=None)
    follow.add_argument("--acceleration-scaling", type=float, default=None)
    follow.add_argument("--sample-interval-s", type=float, default=None)
    follow.add_argument("--joins", choices=("velocity", "at_rest"), default=None,
                        help="how later chunks join (the server's default: velocity)")
    follow.add_argument("--pose", action="store_true", help="plan to the goal's end-effector pose (IK) instead")
    follow.add_argument("--json", action="store_true", help="print the report as JSON")
    return parser.parse_args(argv)


def demo(args: argparse.Namespace) -> int:
    rng = random.Random(args.seed)
    with C2GClient(args.url, args.api_key) as client:
        robot = client.robot(args.robot)
        workspace = client.create_workspace(robot.name, **random_obstacles(robot, rng))
        attempt = 0
        while attempt < DEMO_TRIES:
            attempt += 1
            start, goal = random_configuration(robot, rng), random_configuration(robot, rng)
            began = time.perf_counter()
            result = client.plan(robot.name, workspace, start, goal, timeout_ms=args.timeout_ms)
            round_trip_ms = (time.perf_counter() - began) * 1e3
            if result.status not in ("start_in_collision", "goal_in_collision"):
                break
    if args.json:
        answer = {**result.__dict__, "timing_ms": result.timing_ms.as_dict()}  # the server's keys, as it sent them
        print(json.dumps({"workspace": workspace.__dict__, "result": answer, "attempts": attempt},
                         default=lambda o: o.__dict__, indent=2))
        return 0 if result.success else 1
    print(f"robot {robot.name} ({robot.dof} joints, model {robot.model_version or 'none: RRT-Connect'})")
    print(f"workspace {workspace.id}: {workspace.n_primitives} obstacles, {workspace.n_points} points, "
          f"encoded in {workspace.encode_ms:.1f} ms")
    retried = f" (after {attempt - 1} queries with a start or goal in collision)" if attempt > 1 else ""
    print(f"query{retried}: status {result.status}, planner {result.planner}, {len(result.waypoints)} waypoints, "
          f"length {result.length:.3f} rad")
    stages = ", ".join(f"{k} {v:.1f}" for k, v in result.timing_ms.as_dict().items() if v)
    print(f"timing ms: {stages}; round trip {round_trip_ms:.1f} ms")
    if result.message:
        print(f"note: {result.message}")
    return 0 if result.success else 1


def bench(args: argparse.Namespace) -> int:
    urls = [url.strip() for url in args.urls.split(",") if url.strip()] if args.urls else [args.url]
    report = run_benchmark(urls, args.api_key, args.robot, args.clients, args.duration_s, args.queries,
                           args.timeout_ms, args.seed, memory_interval_s=args.memory_interval_s, inline=args.inline,
                           pause_s=args.pause_s)
    print(format_report(report))
    failed = sum(level.errors for level in report.levels)
    if args.json_out:
        with open(args.json_out, "w") as handle:
            json.dump(report.to_json(), handle, indent=2)
            handle.write("\n")
    return 1 if failed else 0


def follow(args: argparse.Namespace) -> int:
    with C2GClient(args.url, args.api_key) as client:
        scene = client.random_scene(args.robot, args.seed)
        goal, goal_pose = scene.goal, None
        if args.pose:
            pose = client.forward_kinematics(args.robot, [scene.goal])[0][-1]
            goal, goal_pose = None, {"position": [row[3] for row in pose[:3]]}
            if len(scene.goal) >= 6:
                goal_pose["orientation_xyzw"] = rotation_quaternion([row[:3] for row in pose[:3]])
        body = trajectory_request(args.robot, {"id": scene.workspace.id}, scene.start, goal, goal_pose=goal_pose,
                                  timeout_ms=args.timeout_ms, velocity_scaling=args.velocity_scaling,
                                  acceleration_scaling=args.acceleration_scaling,
                                  sample_interval_s=args.sample_interval_s, joins=args.joins)
        report = asyncio.run(follow_stream(client.ws_url, body, args.rate_hz, args.speedup, client.headers))
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
        return 0 if report.reached_goal else 1
    first = "none" if report.first_chunk_ms is None else f"{report.first_chunk_ms:.1f} ms"
    print(f"{args.robot} seed {args.seed}: status {report.status}, reached goal {report.reached_goal}; first chunk "
          f"after {first}, result after {report.result_ms:.1f} ms; {report.chunks} chunks in {report.messages} "
          f"messages, motion {report.motion_duration_s:.2f} s")
    waits = ", ".join(f"{w * 1e3:.1f} ms at t = {t:.2f} s" for t, w in report.waits) or "none"
    print(f"followed at {report.rate_hz:g} Hz (speedup {report.speedup:g}): {report.commands} commands, waited "
          f"{report.waited_s * 1e3:.1f} ms in all ({waits}); largest step between commands "
          f"{report.max_command_step_rad:.4f} rad")
    late = sum(1 for _, late_s, _ in report.switches if late_s > 0)
    print(f"joins: {report.velocity_joins} carried the velocity (largest jump {report.max_switch_jump_rad_s:.2e} "
          f"rad/s, {late} came late), {report.rest_joins} at rest" + "".join(f"; {f}" for f in report.fallbacks))
    if report.message:
        print(f"note: {report.message}")
    return 0 if report.reached_goal else 1


def rotation_quaternion(matrix: list[list[float]]) -> list[float]:
    """A rotation matrix (3, 3) as a unit quaternion (x, y, z, w) (Shepperd's method, no numpy needed)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = matrix
    trace = m00 + m11 + m22
    if trace > 0:
        s = 2.0 * (trace + 1.0) ** 0.5
        q = [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s]
    elif m00 > m11 and m00 > m22:
        s = 2.0 * (1.0 + m00 - m11 - m22) ** 0.5
        q = [0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s]
    elif m11 > m22:
        s = 2.0 * (1.0 + m11 - m00 - m22) ** 0.5
        q = [(m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s]
    else:
        s = 2.0 * (1.0 + m22 - m00 - m11) ** 0.5
        q = [(m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s]
    norm = sum(v * v for v in q) ** 0.5
    return [v / norm for v in q]


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    commands = {"plan": demo, "bench": bench, "follow": follow}
    try:
        sys.exit(commands[args.command](args))
    except C2GAPIError as error:
        sys.exit(f"c2g-client: {error}")
