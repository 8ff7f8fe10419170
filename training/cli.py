"""``c2g-train``: offline tools: robot registration, dataset generation and inspection, model fitting, evaluation
and export, and the roadmap a robot's planner repairs with."""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from service.robots import available_robot_names
from training.register_cli import add_urdf_arguments, register_from_args, register_parser, run_register

TRAIN_EXTRA_MODULES = ("torch", "h5py", "onnx", "matplotlib", "ray")
"""What the 'train' extra (pyproject.toml) brings: without it a command says which extra to install, no traceback."""
TRAIN_EXTRA_HINT = "c2g-train needs the 'train' extra: pip install 'c2g[train]'"


def _dataset_parser(commands) -> None:
    parser = commands.add_parser(
        "dataset", help="generate cost-to-go labels (sharded, resumable)",
        description="Generate labels for a robot of the model stores (--robot), or register your own arm from its "
        "URDF first (--urdf FILE --name NAME): its folder <store>/NAME/ gets robot.urdf, robot.json (planning "
        "settings, derived from the URDF unless --robot-settings) and scenes.json (random-scene parameters, scaled "
        "to the arm's reach unless --scene-config); fit, evaluate, export and c2g-serve then find it by name.")
    robot = parser.add_mutually_exclusive_group(required=True)
    robot.add_argument("--robot", help=f"a robot of the model stores ({', '.join(available_robot_names())})")
    robot.add_argument("--urdf", type=Path, help="register this URDF (as its vendor publishes it) as --name first")
    add_urdf_arguments(parser, urdf_required=False)
    parser.add_argument("--workspaces", type=int, required=True, help="number of random workspaces")
    parser.add_argument("--goals", type=int, required=True, help="goals per workspace (Dijkstra sources)")
    parser.add_argument("--out", type=Path, required=True, help="output directory (created; reused to resume)")
    parser.add_argument("--seed", type=int, default=0, help="dataset seed (default 0)")
    parser.add_argument("--workers", type=int, default=1, help="parallel processes (default 1)")
    parser.add_argument("--ray", dest="ray_address", default=None, metavar="auto|ADDRESS",
                        help="run shard tasks on Ray: 'auto' (running cluster, else a local instance) or an address")
    parser.add_argument("--grid", dest="grid_cells", type=int, default=None,
                        help="grid cells per joint, robots of 2-3 joints (default 128 for 2, 64 for 3)")
    parser.add_argument("--prm-vertices", type=int, default=None,
                        help="roadmap vertices, robots of 4 or more joints (default 5000)")
    parser.add_argument("--shard-size", type=int, default=16, help="workspaces per shard file (default 16)")
    parser.add_argument("--scenes", default="random", metavar="FAMILY[,FAMILY...]",
                        help="scene families, taken in turn per workspace (default random; planar2: circle-gaps; "
                        "arm3/gen3: bookshelf, cage, overhead-bar, tall-gap)")
    parser.add_argument("--region-goals", type=float, default=0.0, metavar="SHARE",
                        help="share of each workspace's goals drawn where its family's queries end (tool point in a "
                        "goal region: inside the compartment, behind the gap); default 0: all goals at random")
    parser.add_argument("--labeller", choices=("drm", "prm"), default=None,
                        help="roadmap robots: drm (default: one cached roadmap per robot, invalidated per workspace; "
                        "cache in $C2G_CACHE_DIR, default ~/.cache/c2g) or prm (a roadmap sampled and checked per "
                        "workspace, the original)")
    parser.add_argument("--roadmaps", type=int, default=1,
                        help="drm: cached roadmaps, workspace i uses roadmap i %% N (default 1)")
    parser.add_argument("--roadmap-seed", type=int, default=0, help="drm: seed of the cached roadmaps (default 0)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _inspect_parser(commands) -> None:
    parser = commands.add_parser("inspect", help="print dataset statistics; optionally plot one workspace")
    parser.add_argument("directory", type=Path)
    parser.add_argument("--png", type=Path, default=None, help="write a figure of one workspace and goal")
    parser.add_argument("--workspace", type=int, default=0, help="stored workspace position for --png")
    parser.add_argument("--goal", type=int, default=0, help="goal number for --png")


def _widths(text: str) -> tuple[int, ...]:
    try:
        widths = tuple(int(w) for w in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated layer widths like 64,128; got {text!r}") from None
    if not widths or min(widths) < 1:
        raise argparse.ArgumentTypeError(f"layer widths must be positive integers; got {text!r}")
    return widths


def _fit_parser(commands) -> None:
    parser = commands.add_parser(
        "fit", help="train a c2g-HOF model on a dataset (checkpointed, resumable)",
        description="Train a c2g-HOF model: Adam on the MSE between predicted and labelled cost-to-go. Each step "
        "takes W random training workspaces and T finite (q, g, cost) tuples from each (W x T = 2,048 tuples by "
        "default, the paper's 2-DoF batch; the paper used 40,000 for 3-DoF and 100,000 for 7-DoF). Tuples come "
        "from per-workspace pools of --tuples-per-pool tuples redrawn each epoch; an epoch uses each pool tuple "
        "about once. Held-out workspaces (split.json) are never trained on. Settings marked * are fixed for a "
        "run: with --resume they come from the checkpoint.")
    parser.add_argument("--data", dest="data_dir", type=Path, required=True, help="dataset directory")
    parser.add_argument("--out", dest="run_dir", type=Path, required=True, help="run directory (created)")
    parser.add_argument("--device", default="cpu", help="cpu (default) or cuda")
    length = parser.add_mutually_exclusive_group()
    length.add_argument("--steps", type=int, default=None, help="total updates, counting those before a resume "
                        "(default 20,000 unless --epochs)")
    length.add_argument("--epochs", type=int, default=None, help="total epochs instead of --steps")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    parser.add_argument("--seed", type=int, default=None, help="* split, initialisation and sampling seed (0)")
    parser.add_argument("--kernels", type=int, default=None, help="* RBF kernels (default 64; gen3 128)")
    parser.add_argument("--lr", type=float, default=None, help="* Adam learning rate (default 3e-4, the paper's)")
    parser.add_argument("--workspaces-per-step", type=int, default=None, help="* W workspaces per step (8)")
    parser.add_argument("--tuples-per-workspace", type=int, default=None, help="* T tuples per workspace (256)")
    parser.add_argument("--goal-tuples-per-workspace", type=int, default=None,
                        help="* of the T tuples, (g, g, 0) ones that teach f(g, g) = 0 (16)")
    parser.add_argument("--direction-weight", type=float, default=None,
                        help="* weight of the direction loss: the cost must fall at unit rate along "
                        "each label's shortest-path step, (f(q) - f(next)) / step = 1 (default 0: values only)")
    parser.add_argument("--init-from", type=Path, default=None,
                        help="start from another run's weights (same robot, kernels and widths); a new run")
    parser.add_argument("--tuples-per-pool", type=int, default=None,
                        help="* pool size per workspace and epoch (4096); memory is about (N dim + P (2 dof + 1)) "
                        "x 4 bytes per workspace")
    parser.add_argument("--holdout-fraction", type=float, default=None,
                        help="* fraction of workspaces held out (0.05; at least one)")
    parser.add_argument("--points-per-step", type=int, default=None,
                        help="* random subset of points per workspace and step (default: all; the encoder on "
                        "2,048 points is most of a CPU step)")
    parser.add_argument("--encoder-widths", type=_widths, default=None, help="* PointNet widths (64,128,256)")
    parser.add_argument("--hof-widths", type=_widths, default=None, help="* HOF layer widths (256,256)")
    parser.add_argument("--head-widths", type=_widths, default=None, help="* two head widths (128,64)")
    parser.add_argument("--checkpoint-every", type=int, default=1000, help="steps between checkpoints (1000)")
    parser.add_argument("--eval-every", type=int, default=200, help="steps between loss.csv rows (200)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _evaluate_parser(commands) -> None:
    parser = commands.add_parser(
        "evaluate", help="held-out RMSE of a trained run or exported model; optionally the cost-map figure",
        description="Evaluate a RUN directory written by `c2g-train fit` (torch) or a MODEL directory written by "
        "`c2g-train export` (through the serving runtime). On the dataset it was trained on, only its held-out "
        "workspaces are used; on another dataset of the same robot, all of them.")
    parser.add_argument("run_dir", type=Path, metavar="RUN|MODEL")
    parser.add_argument("--data", dest="data_dir", type=Path, required=True, help="dataset directory")
    parser.add_argument("--json", dest="json_path", type=Path, default=None,
                        help="report path (default RUN/evaluation.json; for a MODEL, none)")
    parser.add_argument("--png", type=Path, default=None,
                        help="figure over C-space (grid robots: planar2; arm3 as a slice): prediction, truth, error")
    parser.add_argument("--workspace", type=int, default=None, help="workspace index for --png (first evaluated)")
    parser.add_argument("--goal", type=int, default=0, help="goal number for --png (default 0)")
    parser.add_argument("--tuples-per-workspace", type=int, default=None,
                        help="sample this many finite labels per workspace (default: all of them)")
    parser.add_argument("--device", default="cpu", help="cpu (default) or cuda")


def _export_parser(commands) -> None:
    parser = commands.add_parser("export", help="export a trained run for serving (ONNX encoder + head weights)")
    parser.add_argument("run_dir", type=Path, metavar="RUN")
    parser.add_argument("--out", dest="out_dir", type=Path, required=True, help="model directory to write")
    parser.add_argument("--partial", action="store_true",
                        help="export a checkpoint short of its fit's --steps (a stopped run) instead of refusing")


def _roadmap_parser(commands) -> None:
    parser = commands.add_parser(
        "roadmap", help="give a robot the roadmap its planner repairs with (roadmap.npz in its folder)",
        description="Build (or take from the cache, $C2G_CACHE_DIR) the robot's roadmap: vertices within the joint "
        "limits free of self-collision and the table, k-nearest-neighbour edges checked against both once; and "
        "write it into the robot's folder as roadmap.npz, where c2g-serve and the planner find it: a failed descent "
        "is then repaired on it (invalidated per workspace in the background) before RRT-Connect.")
    parser.add_argument("--robot", required=True,
                        help=f"a robot of the model stores ({', '.join(available_robot_names())})")
    parser.add_argument("--vertices", type=int, default=5000, help="roadmap vertices (default 5000)")
    parser.add_argument("--neighbours", type=int, default=12, help="nearest neighbours tried per vertex (default 12)")
    parser.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    parser.add_argument("--out", type=Path, default=None, help="file to write (default: <robot folder>/roadmap.npz)")


def _run_roadmap(args) -> int:
    import os

    from service.planner.roadmap_repair import roadmap_path
    from service.roadmap.cache import default_cache_dir, load_or_build_roadmap, save_roadmap
    from service.roadmap.roadmap import RoadmapSpec
    from service.robots import load_robot
    from training.dataset.spec import DatasetSpecError

    robot = load_robot(args.robot)
    try:
        spec = RoadmapSpec(vertices=args.vertices, neighbours=args.neighbours, seed=args.seed)
    except ValueError as error:  # a clear one-line error, not a traceback
        raise DatasetSpecError(str(error)) from None
    roadmap, info = load_or_build_roadmap(robot, spec, default_cache_dir(os.environ))
    out = args.out or roadmap_path(robot)
    save_roadmap(roadmap, out)
    verb = f"built in {info['seconds']:.1f} s" if info["built"] else "taken from the cache"
    print(f"roadmap of {robot.name}: {len(roadmap.vertices)} vertices, {len(roadmap.edges)} edges, {verb}; wrote "
          f"{out} ({out.stat().st_size / 1e6:.1f} MB)")
    return 0


def _run_fit(args) -> int:
    from training.fit import FitOptions, TrainingSettings, fit

    names = list(TrainingSettings.__dataclass_fields__)
    options = FitOptions(data_dir=args.data_dir, run_dir=args.run_dir, device=args.device, steps=args.steps,
                         epochs=args.epochs, resume=args.resume, checkpoint_every=args.checkpoint_every,
                         eval_every=args.eval_every, progress=not args.no_progress,
                         settings={n: getattr(args, n) for n in names}, init_from=args.init_from)
    print(fit(options).line())
    return 0


def _run_evaluate(args) -> int:
    from training.evaluate import EvaluateOptions, evaluate

    result = evaluate(EvaluateOptions(run_dir=args.run_dir, data_dir=args.data_dir, json_path=args.json_path,
                                      png=args.png, workspace=args.workspace, goal=args.goal,
                                      tuples_per_workspace=args.tuples_per_workspace, device=args.device))
    print(result.line())
    print(f"wrote {args.json_path or args.run_dir / 'evaluation.json'}")
    if args.png is not None:
        print(f"wrote {args.png}")
    return 0


def _run_export(args) -> int:
    from training.export import export_run

    print(f"wrote {export_run(args.run_dir, args.out_dir, partial=args.partial)}")
    return 0


def _run_dataset(args) -> int:
    from training.dataset.executor import run_dataset
    from training.dataset.spec import DatasetSpec, DatasetSpecError

    if args.urdf is None and (args.name or args.robot_settings or args.scene_config or args.store or args.base
                              or args.tip or args.lock or args.package_path):
        raise DatasetSpecError("--name, --base, --tip, --lock, --package-path, --robot-settings, --scene-config and "
                               "--store go with --urdf")
    robot = args.robot if args.urdf is None else register_from_args(args)
    spec = DatasetSpec.create(robot, args.workspaces, args.goals, seed=args.seed, shard_size=args.shard_size,
                              grid_cells=args.grid_cells, prm_vertices=args.prm_vertices, scenes=args.scenes,
                              region_goals=args.region_goals, labeller=args.labeller, roadmaps=args.roadmaps,
                              roadmap_seed=args.roadmap_seed)
    if spec.labeller == "drm":
        _prepare_roadmaps(spec, args.out)
    summary = run_dataset(spec, args.out, workers=args.workers, ray_address=args.ray_address,
                          progress=not args.no_progress)
    print(summary.line())
    return 0


def _prepare_roadmaps(spec, out: Path) -> None:
    """Build (or find) the cached roadmaps of a "drm" dataset before the workers start, and tell them where."""
    import json
    import os

    from service.roadmap.cache import default_cache_dir, load_or_build_roadmap
    from service.robots import load_robot
    from training.dataset.generate import ROADMAP_CACHE_POINTER

    cache_dir = default_cache_dir(os.environ).resolve()
    robot = load_robot(spec.robot)
    for index in range(spec.roadmaps):
        roadmap, info = load_or_build_roadmap(robot, spec.roadmap_spec(index), cache_dir)
        verb = f"built in {info['seconds']:.1f} s" if info["built"] else "cached"
        print(f"roadmap {index}: {len(roadmap.vertices)} vertices, {len(roadmap.edges)} edges, {verb}, "
              f"{info['bytes'] / 1e6:.1f} MB: {info['path']}", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    (out / ROADMAP_CACHE_POINTER).write_text(json.dumps({"cache_dir": str(cache_dir)}) + "\n")


def _run_inspect(args) -> int:
    from training.dataset.inspect import dataset_statistics, format_statistics, plot_workspace
    from training.dataset.reader import LabelDataset

    dataset = LabelDataset(args.directory)
    print(format_statistics(dataset_statistics(dataset)))
    if args.png is not None:
        plot_workspace(dataset, args.workspace, args.goal, args.png)
        print(f"wrote {args.png}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``c2g-train``; without the 'train' extra, one line says to install it (exit code 2)."""
    try:
        return _main(argv)
    except ModuleNotFoundError as error:
        if (error.name or "").split(".")[0] not in TRAIN_EXTRA_MODULES:
            raise
        print(f"{TRAIN_EXTRA_HINT} (module {error.name!r} is missing)", file=sys.stderr)
        return 2


def _missing_extra_note() -> str | None:
    missing = [name for name in TRAIN_EXTRA_MODULES[:2] if importlib.util.find_spec(name) is None]
    return f"note: {', '.join(missing)} not installed; {TRAIN_EXTRA_HINT}" if missing else None


def _main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="c2g-train", description=__doc__, epilog=_missing_extra_note())
    commands = parser.add_subparsers(dest="command", required=True)
    _dataset_parser(commands)
    _inspect_parser(commands)
    _fit_parser(commands)
    _evaluate_parser(commands)
    _export_parser(commands)
    _roadmap_parser(commands)
    register_parser(commands)
    args = parser.parse_args(argv)
    from service.errors import C2GError
    from training.dataset.reader import DatasetError
    from training.dataset.spec import DatasetSpecError
    from training.model.errors import TrainingError

    handlers = {"dataset": _run_dataset, "inspect": _run_inspect, "fit": _run_fit, "evaluate": _run_evaluate,
                "export": _run_export, "roadmap": _run_roadmap, "register": run_register}
    try:
        return handlers[args.command](args)
    except (DatasetSpecError, DatasetError, TrainingError, C2GError) as error:
        print(f"c2g-train {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        kept = {"dataset": "finished shards are kept, rerun to resume",
                "fit": "rerun with --resume to continue from the last checkpoint"}.get(args.command, "stopped")
        print(f"c2g-train {args.command}: interrupted; {kept}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
