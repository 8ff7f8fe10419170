"""``c2g-client``: ``plan --robot R --demo`` (a random scene and query, summarised) and ``bench`` (load test)."""

from __future__ import annotations

import argparse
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
        print(json.dumps({"workspace": workspace.__dict__, "result": result.__dict__, "attempts": attempt},
                         default=lambda o: o.__dict__, indent=2))
        return 0 if result.success else 1
    print(f"robot {robot.name} ({robot.dof} joints, model {robot.model_version or 'none: RRT-Connect'})")
    print(f"workspace {workspace.id}: {workspace.n_primitives} obstacles, {workspace.n_points} points, "
          f"encoded in {workspace.encode_ms:.1f} ms")
    retried = f" (after {attempt - 1} queries with a start or goal in collision)" if attempt > 1 else ""
    print(f"query{retried}: status {result.status}, planner {result.planner}, {len(result.waypoints)} waypoints, "
          f"length {result.length:.3f} rad")
    stages = ", ".join(f"{k} {v:.1f}" for k, v in result.timing_ms.items() if v)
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


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    try:
        sys.exit(demo(args) if args.command == "plan" else bench(args))
    except C2GAPIError as error:
        sys.exit(f"c2g-client: {error}")
