"""``c2g-train``: offline tools (dataset generation and inspection; later fit, evaluate, export)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from service.robots import available_robot_names


def _dataset_parser(commands) -> None:
    parser = commands.add_parser("dataset", help="generate cost-to-go labels (sharded, resumable)")
    parser.add_argument("--robot", required=True, choices=available_robot_names())
    parser.add_argument("--workspaces", type=int, required=True, help="number of random workspaces")
    parser.add_argument("--goals", type=int, required=True, help="goals per workspace (Dijkstra sources)")
    parser.add_argument("--out", type=Path, required=True, help="output directory (created; reused to resume)")
    parser.add_argument("--seed", type=int, default=0, help="dataset seed (default 0)")
    parser.add_argument("--workers", type=int, default=1, help="parallel processes (default 1)")
    parser.add_argument("--ray", dest="ray_address", default=None, metavar="auto|ADDRESS",
                        help="run shard tasks on Ray: 'auto' (running cluster, else a local instance) or an address")
    parser.add_argument("--grid", dest="grid_cells", type=int, default=None,
                        help="grid cells per joint (planar2 default 128, arm3 default 64)")
    parser.add_argument("--prm-vertices", type=int, default=None, help="roadmap vertices (gen3 default 5000)")
    parser.add_argument("--shard-size", type=int, default=16, help="workspaces per shard file (default 16)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _inspect_parser(commands) -> None:
    parser = commands.add_parser("inspect", help="print dataset statistics; optionally plot one workspace")
    parser.add_argument("directory", type=Path)
    parser.add_argument("--png", type=Path, default=None, help="write a figure of one workspace and goal")
    parser.add_argument("--workspace", type=int, default=0, help="stored workspace position for --png")
    parser.add_argument("--goal", type=int, default=0, help="goal number for --png")


def _run_dataset(args) -> int:
    from training.dataset.executor import run_dataset
    from training.dataset.spec import DatasetSpec

    spec = DatasetSpec.create(args.robot, args.workspaces, args.goals, seed=args.seed, shard_size=args.shard_size,
                              grid_cells=args.grid_cells, prm_vertices=args.prm_vertices)
    summary = run_dataset(spec, args.out, workers=args.workers, ray_address=args.ray_address,
                          progress=not args.no_progress)
    print(summary.line())
    return 0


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
    parser = argparse.ArgumentParser(prog="c2g-train", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    _dataset_parser(commands)
    _inspect_parser(commands)
    args = parser.parse_args(argv)
    from service.errors import C2GError
    from training.dataset.reader import DatasetError
    from training.dataset.spec import DatasetSpecError

    try:
        return {"dataset": _run_dataset, "inspect": _run_inspect}[args.command](args)
    except (DatasetSpecError, DatasetError, C2GError) as error:
        print(f"c2g-train {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"c2g-train {args.command}: interrupted; finished shards are kept, rerun to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
