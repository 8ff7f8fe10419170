"""``c2g-bench``: benchmark commands that print figures and write JSON.

Measurements run on one core: the BLAS thread pools are limited before numpy is imported.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

PLANNER_BASELINES = "rrtconnect,rrt-smooth,astar,drm,drm-smooth"  # benchmarks.planner.BASELINE_ROWS (imported late)
EXTRA_OF_MODULE = {"matplotlib": "bench", "torch": "train", "h5py": "train", "onnx": "train", "ray": "train"}
"""The extra (pyproject.toml) that brings each optional module: without it a command says so, no traceback."""


def _problem_arguments(parser: argparse.ArgumentParser, workspaces: int, queries: int) -> None:
    """The benchmark problem flags shared by ``planner`` and ``paper``: robot, sizes, seed, time limit."""
    parser.add_argument("--robot", required=True, help="a robot of the model stores (planar2, arm3, gen3, or your own)")
    parser.add_argument("--workspaces", type=int, default=workspaces)
    parser.add_argument("--queries", type=int, default=queries, help="far-apart solvable queries per workspace")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout-ms", type=float, default=1000.0, help="per-query time limit for every planner")


def _records_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--records", dest="records_path", type=Path, default=None, metavar="PATH",
                        help="also write every per-query record here (outside git, e.g. runs/bench/NAME.json); "
                        "--json holds the settings and per-row summaries only")


def _check_records(parser: argparse.ArgumentParser, records_path: Path | None, json_path: Path) -> None:
    """--records must be a file apart from --json and outside docs/ (argparse error otherwise)."""
    from benchmarks.report import check_records_path

    try:
        check_records_path(records_path, json_path)
    except ValueError as error:
        parser.error(f"--records: {error}")


PLANNING_COMMANDS = ("planner", "paper", "stream", "pose-goals")
"""Commands that time the planner in this process, run with the service's thread settings (``service.threads``)."""


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``c2g-bench``; without the extra a command needs, one line says which (exit code 2)."""
    try:
        return _main(argv)
    except ModuleNotFoundError as error:
        extra = EXTRA_OF_MODULE.get((error.name or "").split(".")[0])
        if extra is None:
            raise
        print(f"c2g-bench needs the '{extra}' extra: pip install 'c2g[{extra}]' (module {error.name!r} is missing)",
              file=sys.stderr)
        return 2


def _main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="c2g-bench", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    foundation = commands.add_parser(
        "foundation", help="FK and collision-checker throughput, and fast-vs-FCL agreement, per robot")
    foundation.add_argument("--robots", default="planar2,arm3,gen3", help="comma-separated robot names")
    foundation.add_argument("--workspaces", type=int, default=20, help="random workspaces per robot (agreement)")
    foundation.add_argument("--configs", type=int, default=10000, help="random configurations per workspace")
    foundation.add_argument("--seed", type=int, default=0)
    foundation.add_argument("--json", dest="json_path", default="bench-results/foundation.json",
                            help="where to write the JSON results")
    dataset = commands.add_parser("dataset", help="dataset-generation time per workspace and worker speed-up")
    dataset.add_argument("--robots", default="planar2,arm3,gen3", help="comma-separated robot names")
    dataset.add_argument("--workspaces", type=int, default=3, help="workspaces labelled per robot")
    dataset.add_argument("--scaling-workspaces", type=int, default=64, help="planar2 workspaces for 1 vs 2 workers")
    dataset.add_argument("--seed", type=int, default=0)
    dataset.add_argument("--labeller", choices=("drm", "prm"), default="drm", help="gen3 labeller (default drm)")
    dataset.add_argument("--cache-dir", default=None, help="drm roadmap cache (default: a temporary folder, so the "
                         "roadmap build is timed; pass $C2G_CACHE_DIR to reuse one)")
    dataset.add_argument("--compare-workspaces", type=int, default=1,
                         help="drm: workspaces also checked with today's fast motion check (slow: ~20 s each)")
    dataset.add_argument("--extra-vertices", default="", help="drm: comma-separated other roadmap sizes, e.g. 20000")
    dataset.add_argument("--no-scaling", action="store_true", help="skip the planar2 1 vs 2 workers run")
    dataset.add_argument("--json", dest="json_path", default="bench-results/dataset.json")
    model = commands.add_parser("model", help="runtime encode and value+gradient times (shipped or random gen3)")
    model.add_argument("--model", type=Path, default=None, help="model directory (default: a random gen3 model)")
    model.add_argument("--repeats", type=int, default=200)
    model.add_argument("--json", dest="json_path", type=Path, default=Path("bench-results/model.json"))
    planner = commands.add_parser("planner", help="c2g planner vs greedy, RRT-Connect, RRT-smooth, A* and DRM on "
                                  "unseen workspaces")
    _problem_arguments(planner, workspaces=50, queries=10)
    planner.add_argument("--model", type=Path, default=None,
                         help="model directory (default: the robot's folder in the model stores)")
    planner.add_argument("--prm", action="store_true", help="also PRM and PRM-smooth (8,000 vertices per workspace)")
    planner.add_argument("--baselines", default=PLANNER_BASELINES, metavar="NAME[,NAME...]|none",
                         help=f"classical rows to run beside c2g and greedy (default {PLANNER_BASELINES}: astar "
                         "on grid robots only, drm and drm-smooth on roadmap robots only; 'none' for a quick c2g vs "
                         "greedy screen)")
    planner.add_argument("--scenes", default="random", metavar="FAMILY[,FAMILY...]",
                         help="scene families (default random; planar2: circle-gaps; arm3/gen3: bookshelf, cage, "
                         "overhead-bar, tall-gap), each on the same scene seeds")
    planner.add_argument("--json", dest="json_path", type=Path, default=None,
                         help="default bench-results/planner-<robot>.json")
    planner.add_argument("--md", dest="md_path", type=Path, default=None,
                         help="also write the per-family comparison table (markdown) here")
    _records_argument(planner)
    scenes = commands.add_parser("scenes", help="draw every scene family of a robot (one seed) into a PNG")
    scenes.add_argument("--robot", required=True, help="a robot of the model stores")
    scenes.add_argument("--seed", type=int, default=0)
    scenes.add_argument("--png", type=Path, required=True)
    compare = commands.add_parser("compare-families", help="two planner --scenes reports (base and new model) on "
                                  "the same problems: c2g pure descent per family against greedy")
    compare.add_argument("--base", type=Path, required=True,
                         help="per-query records (planner --scenes ... --records) of the base model's run")
    compare.add_argument("--new", type=Path, required=True, help="records of the new model's run (same --seed)")
    compare.add_argument("--json", dest="json_path", type=Path, required=True)
    compare.add_argument("--md", dest="md_path", type=Path, default=None)
    paper = commands.add_parser("paper", help="the paper's time and length tables: c2g vs A*, RRT, RRT-Connect, "
                                "RRT-smooth, PRM, PRM-smooth on unseen workspaces")
    _problem_arguments(paper, workspaces=200, queries=50)
    paper.add_argument("--prm-vertices", type=int, default=8000, help="PRM roadmap vertices per workspace")
    paper.add_argument("--model", type=Path, default=None,
                         help="model directory (default: the robot's folder in the model stores)")
    paper.add_argument("--json", dest="json_path", type=Path, default=None,
                       help="default bench-results/paper-<robot>.json")
    paper.add_argument("--md", dest="md_path", type=Path, default=None, help="also write the markdown table here")
    paper.add_argument("--plots", dest="plots_dir", type=Path, default=None, help="write PNG plots into this folder")
    _records_argument(paper)
    limits = commands.add_parser("limits", help="server memory (peak and held above idle) and deadline overruns under "
                                 "concurrent maximum-size requests of each kind, on fresh c2g-serve processes")
    limits.add_argument("--kinds", default="all", help="comma-separated kinds (default all: depth-image, points, "
                        "boxes, plan-goals, plan-inline-new, check, cost)")
    limits.add_argument("--concurrency", type=int, default=4)
    limits.add_argument("--seed", type=int, default=0)
    limits.add_argument("--json", dest="json_path", type=Path, default=Path("bench-results/limits.json"))
    check = commands.add_parser("robot-check", help="a registered robot's collision model: fast checker vs FCL on the "
                                "meshes (soundness, false collisions, free share) and RRT-Connect paths under FCL")
    check.add_argument("--robot", required=True, help="a robot of the model stores")
    check.add_argument("--configurations", type=int, default=100_000)
    check.add_argument("--scenes", type=int, default=10, help="random scenes the obstacle configurations spread over")
    check.add_argument("--problems", type=int, default=100, help="RRT-Connect problems (0: none)")
    check.add_argument("--timeout-ms", type=float, default=10_000)
    check.add_argument("--seed", type=int, default=0)
    check.add_argument("--json", dest="json_path", type=Path, default=None,
                       help="default bench-results/robot-check-<robot>.json")
    stream = commands.add_parser("stream", help="time to the first streamed trajectory chunk and its share of the "
                                 "whole plan, per scene family (plan_streamed vs a whole POST /plan-style plan)")
    stream.add_argument("--robot", default="gen3")
    stream.add_argument("--families", default="random,bookshelf,cage,overhead-bar,tall-gap")
    stream.add_argument("--workspaces", type=int, default=10)
    stream.add_argument("--queries", type=int, default=5)
    stream.add_argument("--seed", type=int, default=0)
    stream.add_argument("--timeout-ms", type=float, default=1000.0)
    stream.add_argument("--first-descent-ms", type=float, default=5.0)
    stream.add_argument("--first-descent-steps", type=int, default=10, help="0: no cap")
    stream.add_argument("--joins", choices=("velocity", "at_rest"), default="velocity",  # PlanOptions.joins
                        help="later chunks carry the velocity across their joins (default) or join at rest")
    stream.add_argument("--no-slow-approach", dest="slow_approach", action="store_false",
                        help="chunks that do not end at the goal brake straight to rest (StreamOptions.slow_approach)")
    stream.add_argument("--json", dest="json_path", type=Path, default=None,
                        help="default bench-results/stream-<robot>.json")
    pose = commands.add_parser("pose-goals", help="planning to reachable end-effector poses (IK goal sets ranked by "
                               "the learned cost-to-go): planned share, IK and total time")
    pose.add_argument("--robot", default="gen3")
    pose.add_argument("--workspaces", type=int, default=20)
    pose.add_argument("--queries", type=int, default=5)
    pose.add_argument("--seed", type=int, default=0)
    pose.add_argument("--timeout-ms", type=float, default=1000.0)
    pose.add_argument("--nearest", action="store_true", help="also plan to the IK solution nearest the start alone")
    pose.add_argument("--json", dest="json_path", type=Path, default=None,
                      help="default bench-results/pose-goals-<robot>.json")
    host = commands.add_parser("host", help="what this machine lets one process's threads do in parallel: thread "
                               "wake-up round trip, and 2-thread over 1-thread speed of compiled (nogil) calls")
    host.add_argument("--round-trips", type=int, default=3000)
    host.add_argument("--rounds", type=int, default=5, help="1 / 2 / 1-thread windows per call length")
    host.add_argument("--window-s", type=float, default=1.0)
    host.add_argument("--json", dest="json_path", type=Path, default=Path("bench-results/host.json"))
    args = parser.parse_args(argv)
    if args.command in PLANNING_COMMANDS:  # as the service plans: one BLAS thread per plan thread
        from service.threads import one_blas_thread

        one_blas_thread()
    if args.command == "host":
        from benchmarks.host import run as run_host

        if args.round_trips < 1 or args.rounds < 1 or args.window_s <= 0:
            parser.error("--round-trips and --rounds must be >= 1 and --window-s > 0")
        run_host(args.round_trips, args.rounds, args.window_s, args.json_path)
        return 0
    if args.command == "stream":
        from benchmarks.streaming import run as run_stream
        from service.scenes.families import parse_families

        run_stream(args.robot, parse_families(args.families, args.robot), args.workspaces, args.queries, args.seed,
                   args.timeout_ms, args.first_descent_ms, args.first_descent_steps or None,
                   args.json_path or Path(f"bench-results/stream-{args.robot}.json"), args.joins, args.slow_approach)
        return 0
    if args.command == "pose-goals":
        from benchmarks.pose_goals import run as run_pose

        run_pose(args.robot, args.workspaces, args.queries, args.seed, args.timeout_ms, args.nearest,
                 args.json_path or Path(f"bench-results/pose-goals-{args.robot}.json"))
        return 0
    if args.command == "robot-check":
        from benchmarks.robot_check import run as run_check

        if args.configurations < 3 or args.scenes < 1 or args.problems < 0:
            parser.error("--configurations must be >= 3, --scenes >= 1 and --problems >= 0")
        run_check(args.robot, args.configurations, args.scenes, args.problems, args.timeout_ms, args.seed,
                  args.json_path or Path(f"bench-results/robot-check-{args.robot}.json"))
        return 0
    if args.command == "limits":
        from benchmarks.request_limits import KINDS, run

        kinds = list(KINDS) if args.kinds == "all" else [k.strip() for k in args.kinds.split(",")]
        unknown = [k for k in kinds if k not in KINDS]
        if unknown:
            parser.error(f"--kinds: expected names of {', '.join(KINDS)}; got {', '.join(unknown)}")
        run(kinds, args.concurrency, args.seed, args.json_path)
        return 0
    if args.command == "compare-families":
        import json

        from benchmarks.family_report import compare_models, comparison_table
        from benchmarks.report import write_report
        from training.provenance import recorded_path

        try:
            rows = compare_models(json.loads(args.base.read_text()), json.loads(args.new.read_text()))
        except ValueError as error:
            parser.error(f"compare-families: {error}")
        table = comparison_table(rows)
        print(table)
        write_report({"benchmark": "compare-families", "base": recorded_path(args.base), "new": recorded_path(args.new),
                      "families": rows}, args.json_path)
        if args.md_path is not None:
            args.md_path.write_text(table)
        return 0
    if args.command == "scenes":
        from benchmarks.family_plots import write_scene_plots
        from service.errors import UnknownRobotError

        try:
            print(f"wrote {write_scene_plots(args.robot, args.png, args.seed)}")
        except UnknownRobotError as error:
            parser.error(f"--robot: {error}")
        return 0
    if args.command == "paper":
        from benchmarks.paper import PaperBenchmarkOptions, run_paper_benchmark

        options = PaperBenchmarkOptions(robot=args.robot, workspaces=args.workspaces, queries=args.queries,
                                        seed=args.seed, timeout_ms=args.timeout_ms, prm_vertices=args.prm_vertices,
                                        model_dir=args.model)
        json_path = args.json_path or Path(f"bench-results/paper-{args.robot}.json")
        _check_records(parser, args.records_path, json_path)
        return run_paper_benchmark(options, json_path, args.md_path, args.plots_dir, args.records_path)
    if args.command == "planner":
        from benchmarks.planner import PlannerBenchmarkOptions, run_planner_benchmark
        from service.scenes import UnknownSceneFamilyError, parse_families

        try:
            scenes = parse_families(args.scenes, args.robot)
        except UnknownSceneFamilyError as error:
            parser.error(f"--scenes: {error}")
        from benchmarks.planner import BASELINE_ROWS

        baselines = () if args.baselines.strip() == "none" else tuple(n.strip() for n in args.baselines.split(","))
        unknown = [n for n in baselines if n not in BASELINE_ROWS]
        if unknown or len(set(baselines)) != len(baselines):
            parser.error(f"--baselines: expected distinct names of {', '.join(BASELINE_ROWS)}, or none; "
                         f"got {args.baselines!r}")
        options = PlannerBenchmarkOptions(robot=args.robot, workspaces=args.workspaces, queries=args.queries,
                                          seed=args.seed, timeout_ms=args.timeout_ms, model_dir=args.model,
                                          prm=args.prm, scenes=scenes, baselines=baselines)
        json_path = args.json_path or Path(f"bench-results/planner-{args.robot}.json")
        _check_records(parser, args.records_path, json_path)
        return run_planner_benchmark(options, json_path, args.md_path, args.records_path)
    if args.command == "model":
        from benchmarks.model import run_model_benchmark

        return run_model_benchmark(args.model, args.json_path, repeats=args.repeats)
    if args.command == "dataset":
        from benchmarks.dataset import DatasetBenchmarkOptions, run_dataset_benchmark

        options = DatasetBenchmarkOptions(robots=tuple(args.robots.split(",")), workspaces=args.workspaces,
                                          scaling_workspaces=args.scaling_workspaces, seed=args.seed,
                                          labeller=args.labeller, cache_dir=args.cache_dir,
                                          compare_workspaces=args.compare_workspaces,
                                          extra_vertices=tuple(int(v) for v in args.extra_vertices.split(",") if v),
                                          scaling=not args.no_scaling)
        return run_dataset_benchmark(options, args.json_path)
    if args.command == "foundation":
        from benchmarks.foundation import FoundationBenchmarkOptions, run_foundation_benchmark

        options = FoundationBenchmarkOptions(robots=tuple(args.robots.split(",")), workspaces=args.workspaces,
                                             configs_per_workspace=args.configs, seed=args.seed)
        return run_foundation_benchmark(options, args.json_path)
    return 2  # pragma: no cover - argparse rejects unknown commands


if __name__ == "__main__":
    sys.exit(main())
