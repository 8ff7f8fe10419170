"""Measure two c2g replicas that share a Redis workspace store (docs/service.md, "Scaling out: measured").

Starts its own ``redis-server`` on ``--redis-port`` (no persistence); start both replicas with
``C2G_REDIS_URL=redis://127.0.0.1:<port>/0`` (before or after: they connect when asked). Then:

1. first plan by id on the replica that did not create the workspace vs a local hit, for ``--workspaces`` random
   scenes (round trips, ms, and the server's ``timing_ms.workspace``: fetch + rebuild);
2. Redis killed under load (by id and inline, both replicas) and restarted after ``--down-s``: statuses seen, the
   503s for an id only Redis could know, how long after Redis returns that id plans on the other replica, and the
   load's latency per second around the restart (skipped with ``--no-restart``).

``--points N`` plans in point clouds of N points (drawn inside the random boxes) instead of the boxes. ``--settle-s S``
waits S seconds after a workspace's local plans before the first plan on the other replica (a workspace created
earlier, whose background work on the creating replica, e.g. gen3's roadmap invalidation, is done and shared). Part 1
also reports the other replica's process CPU seconds over it (``process_cpu_seconds_total``; one worker).

    python tools/store_probe.py --urls http://127.0.0.1:8001,http://127.0.0.1:8002 --redis-port 6390
"""

from __future__ import annotations

import argparse
import json
import math
import random
import re
import shutil
import statistics
import subprocess
import threading
import time

import httpx
from c2g_client import C2GClient
from c2g_client.demo import random_configuration, random_obstacles


def start_redis(port: int) -> subprocess.Popen:
    process = subprocess.Popen([shutil.which("redis-server"), "--port", str(port), "--bind", "127.0.0.1", "--save",
                                "", "--appendonly", "no"], stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    time.sleep(0.3)
    return process


def plan(http: httpx.Client, body: dict) -> tuple[int, float, dict]:
    began = time.perf_counter()
    response = http.post("/plan", json=body)
    elapsed = (time.perf_counter() - began) * 1e3
    return response.status_code, elapsed, response.json() if response.status_code == 200 else {}


def cloud_of(obstacles: dict, points: int, rng: random.Random) -> dict:
    """A point cloud of ``points`` points drawn uniformly inside ``random_obstacles``' boxes (yawed), as a sensor
    would give (3-D robots)."""
    boxes, cloud = obstacles["boxes"], []
    for k in range(points):
        box = boxes[k % len(boxes)]
        u = [(rng.random() - 0.5) * side for side in box["size"]]
        c, s = math.cos(box["yaw"]), math.sin(box["yaw"])
        cloud.append([box["center"][0] + c * u[0] - s * u[1], box["center"][1] + s * u[0] + c * u[1],
                      box["center"][2] + u[2]])
    return {"points": cloud}


def process_cpu_s(http: httpx.Client) -> float:
    """The server's ``process_cpu_seconds_total`` (s) from its /metrics."""
    match = re.search(r"^process_cpu_seconds_total (\S+)$", http.get("/metrics").text, re.MULTILINE)
    return float(match.group(1)) if match else float("nan")


def first_plan_on_the_other(a: httpx.Client, b: httpx.Client, robot: str, count: int, seed: int,
                            points: int = 0, settle_s: float = 0.0) -> list[dict]:
    rng, rows = random.Random(seed), []
    with C2GClient(str(a.base_url)) as client:
        info = client.robot(robot)
        while len(rows) < count:
            obstacles = random_obstacles(info, rng)
            if points:
                obstacles = cloud_of(obstacles, points, rng)
            created = a.post("/workspaces", json={"robot": robot, **obstacles}).json()
            for _ in range(20):
                body = client.plan_request(robot, created["id"], random_configuration(info, rng),
                                           random_configuration(info, rng), timeout_ms=1000)
                status, _, result = plan(a, body)
                if status == 200 and result["status"] == "success":
                    break
            else:
                continue
            local_plans = [plan(a, body) for _ in range(5)]
            local = [ms for _, ms, _ in local_plans]
            time.sleep(settle_s)
            status, first_ms, first = plan(b, body)
            later = [plan(b, body)[1] for _ in range(5)]
            rows.append({"encode_ms": created["encode_ms"], "local_hit_ms": statistics.median(local),
                         "first_other_ms": first_ms, "first_other_status": status,
                         "first_other_workspace_ms": first.get("timing_ms", {}).get("workspace"),
                         "other_hits_ms": statistics.median(later),
                         "first_other_timing_ms": first.get("timing_ms"),
                         "local_hit_timing_ms": local_plans[-1][2].get("timing_ms")})
    return rows


def restart_under_load(a: httpx.Client, b: httpx.Client, urls: list[str], redis_port: int, redis: subprocess.Popen,
                       robot: str, down_s: float, seed: int) -> dict:
    rng = random.Random(seed)
    with C2GClient(urls[0]) as client:
        info = client.robot(robot)
        obstacles = random_obstacles(info, rng)
        known = client.create_workspace(robot, **obstacles).id
        bodies = []
        while len(bodies) < 10:
            body = client.plan_request(robot, known, random_configuration(info, rng), random_configuration(info, rng),
                                       timeout_ms=1000)
            if plan(a, body)[2].get("status") == "success":
                bodies.append(body)
    for body in bodies:
        plan(b, body)  # cached on both now
    inline = [dict(body, workspace=obstacles) for body in bodies[:3]]
    log: list[tuple[float, str, int, float]] = []  # (t, kind, status, ms)
    done = threading.Event()
    t0 = time.perf_counter()

    def load(index: int) -> None:
        with httpx.Client(base_url=urls[index % 2], timeout=30) as http:
            k = index
            while not done.is_set():
                kind, body = ("inline", inline[k % 3]) if k % 4 == 3 else ("id", bodies[k % len(bodies)])
                status, ms, _ = plan(http, body)
                log.append((time.perf_counter() - t0, kind, status, ms))
                k += 1

    threads = [threading.Thread(target=load, args=(i,)) for i in range(4)]
    for thread in threads:
        thread.start()
    time.sleep(3)
    redis.kill()
    redis.wait()
    killed = time.perf_counter() - t0
    unshared = a.post("/workspaces", json={"robot": robot, **random_obstacles(info, rng)}).json()["id"]
    probe = dict(bodies[0], workspace={"id": unshared})
    probes: list[tuple[float, str, int, float]] = []

    def probe_both(until: float) -> None:
        while time.perf_counter() - t0 < until:
            for name, http in (("a", a), ("b", b)):
                status, ms, _ = plan(http, probe)
                probes.append((time.perf_counter() - t0, name, status, ms))
            time.sleep(0.1)

    probe_both(killed + down_s)
    redis = start_redis(redis_port)
    returned = time.perf_counter() - t0
    probe_both(returned + 8)
    done.set()
    for thread in threads:
        thread.join()
    back = next((t for t, name, status, _ in probes if name == "b" and status == 200 and t > returned), None)
    windows = {}
    for t, kind, status, ms in log:
        if kind == "id" and status == 200:
            windows.setdefault(int(t), []).append(ms)
    return {"redis": redis, "killed_s": round(killed, 2), "returned_s": round(returned, 2),
            "load_statuses": {str(s): sum(1 for *_, st, _ in log if st == s) for s in {st for _, _, st, _ in log}},
            "load_5xx": sum(1 for _, _, st, _ in log if st >= 500),
            "probe_b_statuses_while_down": sorted({st for t, n, st, _ in probes if n == "b" and t < returned}),
            "probe_a_statuses": sorted({st for _, n, st, _ in probes if n == "a"}),
            "other_replica_plans_the_unshared_id_after_s": None if back is None else round(back - returned, 2),
            "probe_b_ms_after": [round(ms, 1) for t, n, st, ms in probes if n == "b" and st == 200][:6],
            "load_by_id_p50_ms_per_s": {s: round(statistics.median(v), 1) for s, v in sorted(windows.items())}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--urls", required=True, help="two replicas' base URLs joined by ','")
    parser.add_argument("--redis-port", type=int, required=True)
    parser.add_argument("--robot", default="gen3")
    parser.add_argument("--workspaces", type=int, default=10)
    parser.add_argument("--down-s", type=float, default=5.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--points", type=int, default=0,
                        help="plan in point clouds of this many points (inside the random boxes) instead of boxes")
    parser.add_argument("--no-restart", action="store_true", help="measure the first plans only (part 1)")
    parser.add_argument("--settle-s", type=float, default=0.0,
                        help="wait this long before each first plan on the other replica")
    args = parser.parse_args()
    if args.settle_s < 0:
        parser.error(f"--settle-s must be >= 0; got {args.settle_s}")
    urls = args.urls.split(",")
    redis = start_redis(args.redis_port)
    with httpx.Client(base_url=urls[0], timeout=30) as a, httpx.Client(base_url=urls[1], timeout=30) as b:
        for http in (a, b):
            while http.get("/readyz").json()["workspace_store"]["state"] != "up":
                time.sleep(0.5)
        cpu_before = process_cpu_s(b)
        rows = first_plan_on_the_other(a, b, args.robot, args.workspaces, args.seed, args.points, args.settle_s)
        time.sleep(2.0)  # the other replica's background work for the last workspace
        other_cpu_s = process_cpu_s(b) - cpu_before
        extra = [r["first_other_ms"] - r["local_hit_ms"] for r in rows]
        budget = [r["encode_ms"] + 20 for r in rows]
        print(json.dumps({"first_plan_on_the_other_replica": rows,
                          "median_extra_ms": round(statistics.median(extra), 1), "max_extra_ms": round(max(extra), 1),
                          "within_encode_plus_20_ms": sum(e <= t for e, t in zip(extra, budget, strict=True)),
                          "of": len(rows), "workspace_ms_median": statistics.median(
                              r["first_other_workspace_ms"] for r in rows),
                          "other_replica_cpu_s": round(other_cpu_s, 2),
                          "other_replica_cpu_s_per_workspace": round(other_cpu_s / len(rows), 3)}, indent=1))
        if args.no_restart:
            redis.kill()
            return
        result = restart_under_load(a, b, urls, args.redis_port, redis, args.robot, args.down_s, args.seed + 1)
    redis = result.pop("redis")
    print(json.dumps(result, indent=1))
    redis.kill()


if __name__ == "__main__":
    main()
