"""``c2g-train fit``: train a C2GNet on a label dataset (Adam, MSE on cost-to-go; optionally a direction loss
on the labels' shortest-path steps), checkpointed and resumable.

Each step draws W training workspaces and T finite (q, g, cost) tuples from each (W T tuples: 2,048 by default,
the paper's 2-DoF batch); the tuples come from per-workspace pools of P tuples redrawn every epoch (one epoch:
every pool tuple used about once). Run directory: checkpoint.pt, split.json, model_config.json, loss.csv,
loss.png, metrics.json.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from training.dataset.reader import LabelDataset
from training.dataset.spec import DatasetSpec
from training.model import curves
from training.model.checkpoint import checkpoint_path, load_checkpoint, save_checkpoint
from training.model.data import SPLIT_NAME, Split, TuplePool, build_pools, sample_batch, split_workspaces
from training.model.errors import TrainingError
from training.model.network import C2GNet, model_config_for
from training.model.successors import GridSuccessors, RoadmapSuccessors
from training.provenance import recorded_path

DEFAULT_STEPS = 20_000
PRE_GOAL_TUPLE_DEFAULTS = {"goal_tuples_per_workspace": 0, "direction_weight": 0.0}  # runs from before these
HELDOUT_CHUNK = 16  # held-out workspaces per evaluation batch


@dataclass(frozen=True)
class TrainingSettings:
    """What determines the trained weights (fixed for a run; a resume must not change them)."""

    seed: int = 0
    kernels: int | None = None  # None: the robot's scenes.json's model_kernels (64 planar2/arm3, 128 gen3)
    lr: float = 3e-4
    workspaces_per_step: int = 8
    tuples_per_workspace: int = 256
    goal_tuples_per_workspace: int = 16  # of those, (g, g, 0) tuples that teach f(g, g) = 0
    tuples_per_pool: int = 4096
    holdout_fraction: float = 0.05
    points_per_step: int | None = None  # None: every stored point of each workspace
    encoder_widths: tuple[int, ...] = (64, 128, 256)
    hof_widths: tuple[int, ...] = (256, 256)
    head_widths: tuple[int, ...] = (128, 64)
    direction_weight: float = 0.0  # weight of the direction (unit slope along shortest paths) loss


@dataclass(frozen=True)
class FitOptions:
    """A fit call. ``settings`` fields left None take the defaults, or on --resume the checkpoint's values."""

    data_dir: Path
    run_dir: Path
    device: str = "cpu"
    steps: int | None = None  # total updates, counting those before a resume; default DEFAULT_STEPS
    epochs: int | None = None  # alternatively, total epochs
    resume: bool = False
    checkpoint_every: int = 1000
    eval_every: int = 200
    progress: bool = True
    settings: dict = field(default_factory=dict)  # TrainingSettings field -> value given on the command line
    init_from: Path | None = None  # a run directory whose weights start this run (fine-tuning; same model config)


@dataclass(frozen=True)
class FitResult:
    steps: int
    seconds: float
    heldout_rmse_rad: float
    heldout_relative_rmse: float
    run_dir: Path

    def line(self) -> str:
        return (f"trained {self.steps} steps in {self.seconds:.1f} s: held-out RMSE {self.heldout_rmse_rad:.4f} rad "
                f"(relative {self.heldout_relative_rmse:.3f}); run in {self.run_dir}")


def _resolve(options: FitOptions, stored: dict | None) -> TrainingSettings:
    given = {k: v for k, v in options.settings.items() if v is not None}
    unknown = set(given) - set(TrainingSettings.__dataclass_fields__)
    if unknown:
        raise TrainingError(f"unknown training settings {sorted(unknown)}")
    if stored is None:
        settings = TrainingSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in given.items()})
    else:
        stored = {**PRE_GOAL_TUPLE_DEFAULTS, **stored}  # runs from before a setting existed trained without it
        settings = TrainingSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in stored.items()})
        clashes = [f"--{k.replace('_', '-')} {v} (run: {getattr(settings, k)})" for k, v in given.items()
                   if (tuple(v) if isinstance(v, list) else v) != getattr(settings, k)]
        if clashes:
            raise TrainingError(f"--resume continues {options.run_dir} with its own settings; drop "
                                f"{', '.join(clashes)} or start a new run directory")
    for name in ("workspaces_per_step", "tuples_per_workspace", "tuples_per_pool", "points_per_step"):
        if getattr(settings, name) is not None and getattr(settings, name) < 1:
            raise TrainingError(f"--{name.replace('_', '-')} must be at least 1; got {getattr(settings, name)}")
    if not 0 <= settings.goal_tuples_per_workspace < settings.tuples_per_workspace:
        raise TrainingError(f"--goal-tuples-per-workspace must be in [0, {settings.tuples_per_workspace}) "
                            f"(below --tuples-per-workspace); got {settings.goal_tuples_per_workspace}")
    if settings.kernels is not None and settings.kernels < 1:
        raise TrainingError(f"--kernels must be at least 1; got {settings.kernels}")
    if not settings.direction_weight >= 0:
        raise TrainingError(f"--direction-weight must be >= 0; got {settings.direction_weight}")
    if not settings.lr > 0:
        raise TrainingError(f"--lr must be positive; got {settings.lr}")
    return settings


def _check_options(options: FitOptions) -> None:
    for name in ("steps", "epochs"):
        value = getattr(options, name)
        if value is not None and value < 1:
            raise TrainingError(f"--{name} must be at least 1; got {value}")
    if options.steps is not None and options.epochs is not None:
        raise TrainingError("give --steps or --epochs, not both")
    if options.checkpoint_every < 1 or options.eval_every < 1:
        raise TrainingError("--checkpoint-every and --eval-every must be at least 1")
    if not Path(options.data_dir).is_dir():
        raise TrainingError(f"--data {options.data_dir} is not a directory; expected a dataset written by "
                            "`c2g-train dataset`")
    if options.device not in ("cpu", "cuda") and not options.device.startswith("cuda:"):
        raise TrainingError(f"--device must be cpu or cuda; got {options.device!r}")
    if options.device.startswith("cuda") and not torch.cuda.is_available():
        raise TrainingError("--device cuda: no CUDA device is available to torch here; use --device cpu")
    exists = checkpoint_path(options.run_dir).exists()
    if options.init_from is not None and options.resume:
        raise TrainingError("--init-from starts a new run; it cannot be combined with --resume")
    if options.init_from is not None and not checkpoint_path(options.init_from).exists():
        raise TrainingError(f"--init-from {options.init_from} holds no {checkpoint_path(options.init_from).name}; "
                            "expected a run directory written by `c2g-train fit`")
    if exists and not options.resume:
        raise TrainingError(f"{options.run_dir} already holds a run ({checkpoint_path(options.run_dir).name}); "
                            "pass --resume to continue it, or choose another --out")


def _successors(dataset: LabelDataset, settings: TrainingSettings) -> GridSuccessors | RoadmapSuccessors | None:
    if settings.direction_weight == 0:
        return None
    from service.robots import load_robot

    robot = load_robot(dataset.spec.robot)
    if dataset.spec.grid_cells is None:
        return RoadmapSuccessors(robot)
    return GridSuccessors(robot, dataset.spec.grid_cells)


def training_loss(model: C2GNet, batch: list[torch.Tensor], direction_weight: float) -> torch.Tensor:
    """MSE (rad²) of the predicted cost on a batch (points, q, g, cost[, successor, step]); with successors, plus
    ``direction_weight`` x the mean squared error of the slope (f(q) - f(successor)) / step against 1 over the
    tuples that have a successor (step > 0)."""
    points, q, g, cost = batch[:4]
    if direction_weight == 0 or len(batch) < 6:
        return torch.nn.functional.mse_loss(model(points, q, g), cost)
    successor, step = batch[4:]
    both = model(points, torch.cat([q, successor], dim=1), torch.cat([g, g], dim=1))
    value, ahead = both[:, :q.shape[1]], both[:, q.shape[1]:]
    has = step > 0
    slope = (value - ahead)[has] / step[has]
    direction = (slope - 1.0).square().mean() if bool(has.any()) else value.new_zeros(())
    return torch.nn.functional.mse_loss(value, cost) + direction_weight * direction


def heldout_rmse(model: C2GNet, pool: TuplePool, device: str) -> float:
    """RMSE (rad) of the model on every tuple of a pool, in chunks of workspaces."""
    squared, count = 0.0, 0
    with torch.no_grad():
        for start in range(0, len(pool), HELDOUT_CHUNK):
            part = slice(start, start + HELDOUT_CHUNK)
            tensors = [torch.from_numpy(a[part]).to(device) for a in (pool.points, pool.q, pool.g, pool.cost)]
            error = model(*tensors[:3]) - tensors[3]
            squared += float(error.double().square().sum())
            count += error.numel()
    return math.sqrt(squared / count)


def fit(options: FitOptions) -> FitResult:
    """Train (or resume) a run; returns the final held-out RMSE. TrainingError on unusable arguments or dirs."""
    _check_options(options)
    dataset = LabelDataset(options.data_dir)
    run_dir = Path(options.run_dir)
    stored = load_checkpoint(run_dir) if options.resume else None
    if stored is not None and DatasetSpec.from_json(stored["dataset_spec"]) != dataset.spec:
        differences = DatasetSpec.from_json(stored["dataset_spec"]).differences(dataset.spec)
        raise TrainingError(f"--data {options.data_dir} is not the dataset {run_dir} was trained on "
                            f"(run vs --data: {'; '.join(differences)})")
    settings = _resolve(options, stored["options"] if stored else None)
    config = model_config_for(dataset.spec.robot, settings.kernels, encoder_widths=settings.encoder_widths,
                              hof_widths=settings.hof_widths, head_widths=settings.head_widths)
    run_dir.mkdir(parents=True, exist_ok=True)
    if stored is None:
        split = split_workspaces(dataset, settings.holdout_fraction, settings.seed)
        (run_dir / SPLIT_NAME).write_text(split.to_json())
        (run_dir / "model_config.json").write_text(json.dumps(config.to_dict(), indent=1))
    else:
        split = Split.read(run_dir)
        split.check(dataset)
    w, t, p = settings.workspaces_per_step, settings.tuples_per_workspace, settings.tuples_per_pool
    steps_per_epoch = max(1, math.ceil(len(split.train_positions) * p / (w * t)))
    total = options.steps or (options.epochs * steps_per_epoch if options.epochs else DEFAULT_STEPS)

    torch.manual_seed(settings.seed)
    model = C2GNet(config).to(options.device)
    optimizer = torch.optim.Adam(model.parameters(), lr=settings.lr)
    rng = np.random.default_rng(np.random.SeedSequence(settings.seed, spawn_key=(3,)))
    step = stored["step"] if stored else 0
    epoch = step // steps_per_epoch
    successors = _successors(dataset, settings)
    pools = build_pools(dataset, {"train": split.train_positions, "heldout": split.heldout_positions}, p,
                        settings.seed, epoch, successors)
    running, seconds_before = [0.0, 0], 0.0
    init_from = (stored or {}).get("init_from") or (recorded_path(options.init_from) if options.init_from else None)
    base_specs = (stored or {}).get("base_dataset_specs") or (
        base_dataset_specs(Path(options.init_from)) if stored is None and options.init_from is not None else [])
    if stored is None and options.init_from is not None:
        _initialise_from(model, Path(options.init_from), config, dataset, split)
        curves.write_rows(run_dir, [(0, math.nan, heldout_rmse(model, pools["heldout"], options.device))])
    elif stored is None:
        model.head.cost_scale.fill_(pools["train"].mean_cost())
        curves.write_rows(run_dir, [(0, math.nan, heldout_rmse(model, pools["heldout"], options.device))])
    else:
        model.load_state_dict(stored["model_state"])
        optimizer.load_state_dict(stored["optimizer_state"])
        rng.bit_generator.state = stored["rng"]["numpy"]
        torch.set_rng_state(stored["rng"]["torch"])
        running, seconds_before = list(stored["running"]), float(stored["training_seconds"])
        curves.truncate_after(run_dir, step)

    def checkpoint() -> None:
        save_checkpoint(run_dir, {"step": step, "epoch": epoch, "model_state": model.state_dict(),
                                  "optimizer_state": optimizer.state_dict(),
                                  "rng": {"numpy": rng.bit_generator.state, "torch": torch.get_rng_state()},
                                  "model_config": config.to_dict(), "dataset_spec": dataset.spec.to_json(),
                                  "options": asdict(settings), "running": running, "init_from": init_from,
                                  "base_dataset_specs": base_specs, "target_steps": total,
                                  "training_seconds": seconds_before + time.perf_counter() - started})

    def log_row() -> float:
        rmse = heldout_rmse(model, pools["heldout"], options.device)
        curves.append_row(run_dir, step, running[0] / running[1] if running[1] else math.nan, rmse)
        running[:] = [0.0, 0]
        return rmse

    from tqdm import tqdm

    started = time.perf_counter()
    bar = tqdm(total=total, initial=step, disable=not options.progress, unit="step", desc="fit", dynamic_ncols=True)
    model.train()
    while step < total:
        if step // steps_per_epoch != epoch:
            epoch = step // steps_per_epoch
            pools["train"] = build_pools(dataset, {"train": split.train_positions}, p, settings.seed, epoch,
                                         successors)["train"]
        batch = sample_batch(pools["train"], w, t, rng, settings.points_per_step, settings.goal_tuples_per_workspace)
        loss = training_loss(model, [torch.from_numpy(a).to(options.device) for a in batch], settings.direction_weight)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        step += 1
        running[0] += loss.item()
        running[1] += 1
        bar.update(1)
        if step % 50 == 0:
            bar.set_postfix(rmse=f"{math.sqrt(loss.item()):.3f}")
        if step % options.eval_every == 0 and step < total:
            log_row()
        if step % options.checkpoint_every == 0 and step < total:
            checkpoint()
    bar.close()
    model.eval()
    final_rows = curves.read_rows(run_dir)
    rmse = log_row() if not final_rows or final_rows[-1][0] != step else final_rows[-1][2]
    checkpoint()
    seconds = seconds_before + time.perf_counter() - started
    curves.plot_curves(run_dir)
    result = FitResult(step, seconds, rmse, rmse / pools["heldout"].mean_cost(), run_dir)
    _write_metrics(run_dir, result, pools, split, settings, steps_per_epoch, options.device,
                   float(model.head.cost_scale), init_from)
    return result


def _initialise_from(model: C2GNet, source: Path, config, dataset: LabelDataset, split: Split) -> None:
    """Copy another run's weights into ``model``.

    TrainingError unless that run has the same model config, and, when it trained on this same dataset, the same
    held-out workspaces (otherwise this run's held-out figures would count workspaces the weights were fitted to).
    """
    source_payload = load_checkpoint(source)
    if source_payload["model_config"] != config.to_dict():
        raise TrainingError(f"--init-from {source} trained a different model (its model config differs from this "
                            "run's: robot, kernels and widths must match)")
    if DatasetSpec.from_json(source_payload["dataset_spec"]) == dataset.spec:  # specs from before a field: its default
        source_split = Split.read(source)
        if source_split.heldout_indices != split.heldout_indices:
            raise TrainingError(f"--init-from {source} trained on this dataset with other held-out workspaces "
                                f"(split seed {source_split.seed}); use --seed {source_split.seed} so the "
                                "held-out set stays unseen")
    model.load_state_dict(source_payload["model_state"])


def base_dataset_specs(source: Path) -> list[str]:
    """The dataset specs (JSON) that trained the weights a fine-tuning run starts from: the --init-from run's
    own dataset and, recursively, those its weights came from (newest first, duplicates dropped)."""
    payload = load_checkpoint(Path(source))
    specs = [payload["dataset_spec"], *payload.get("base_dataset_specs", [])]
    return list(dict.fromkeys(specs))


def _write_metrics(run_dir: Path, result: FitResult, pools: dict, split: Split, settings: TrainingSettings,
                   steps_per_epoch: int, device: str, cost_scale: float, init_from: str | None) -> None:
    heldout = pools["heldout"]
    metrics = {"steps": result.steps, "training_seconds": result.seconds, "device": device,
               "heldout_rmse_rad": result.heldout_rmse_rad, "heldout_relative_rmse": result.heldout_relative_rmse,
               "heldout_mean_cost_rad": heldout.mean_cost(), "heldout_workspaces": len(heldout),
               "heldout_tuples": int(heldout.cost.size), "train_workspaces": len(split.train_positions),
               "train_tuples_per_epoch": len(split.train_positions) * settings.tuples_per_pool,
               "tuples_per_step": settings.workspaces_per_step * settings.tuples_per_workspace,
               "steps_per_epoch": steps_per_epoch, "cost_scale_rad": cost_scale, "init_from": init_from}
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=1))
