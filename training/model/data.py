"""Training data: a workspace split and per-workspace pools of finite (q, g, cost) tuples drawn from a LabelDataset.

Only the pools and the points stay in memory, never the cost matrices: a pool of P tuples holds
points (N, dim) float32 m, q and g (P, dof) float32 rad and cost (P,) float32 rad per workspace.
Every draw is seeded from (seed, purpose, epoch, workspace index), so a pool can be redrawn exactly on resume.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from training.dataset.reader import LabelDataset, WorkspaceSample
from training.model.errors import TrainingError
from training.model.successors import GridSuccessors, RoadmapSuccessors

SPLIT_NAME = "split.json"
_TRAIN_POOL, _HELDOUT_POOL, _SPLIT = 1, 2, 0


@dataclass(frozen=True)
class Split:
    """Held-out workspaces by stored position, with their dataset-wide indices and scene seeds."""

    heldout_positions: tuple[int, ...]
    heldout_indices: tuple[int, ...]
    heldout_scene_seeds: tuple[int, ...]
    train_positions: tuple[int, ...]
    seed: int

    def to_json(self) -> str:
        return json.dumps({"seed": self.seed, "heldout_positions": list(self.heldout_positions),
                           "heldout_workspace_indices": list(self.heldout_indices),
                           "heldout_scene_seeds": list(self.heldout_scene_seeds),
                           "train_positions": list(self.train_positions)}, indent=1)

    @classmethod
    def read(cls, run_dir: Path) -> Split:
        path = Path(run_dir) / SPLIT_NAME
        if not path.exists():
            raise TrainingError(f"{path} is missing; expected a run directory written by `c2g-train fit`")
        raw = json.loads(path.read_text())
        return cls(tuple(raw["heldout_positions"]), tuple(raw["heldout_workspace_indices"]),
                   tuple(raw["heldout_scene_seeds"]), tuple(raw["train_positions"]), int(raw["seed"]))

    def check(self, dataset: LabelDataset) -> None:
        """TrainingError unless ``dataset`` still holds these workspaces at these positions (shards may vanish)."""
        n = len(self.heldout_positions) + len(self.train_positions)
        changed = len(dataset) != n or any(
            (s.index, s.scene_seed) != (i, seed) for s, i, seed in zip(
                (dataset.read(p) for p in self.heldout_positions), self.heldout_indices, self.heldout_scene_seeds,
                strict=True))
        if changed:
            raise TrainingError(f"{dataset.directory} no longer holds the {n} workspaces of this run's {SPLIT_NAME} "
                                f"(it holds {len(dataset)}; missing shards: {dataset.missing_shards})")


def split_workspaces(dataset: LabelDataset, holdout_fraction: float, seed: int) -> Split:
    """A deterministic split by workspace: round(fraction * n) held out, at least one, at least one for training."""
    n = len(dataset)
    if n < 2:
        raise TrainingError(f"{dataset.directory} holds {n} workspace(s); training needs at least 2 (one held out)")
    if not 0.0 <= holdout_fraction < 1.0:
        raise TrainingError(f"--holdout-fraction must be in [0, 1); got {holdout_fraction}")
    held = min(n - 1, max(1, round(holdout_fraction * n)))
    order = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_SPLIT,))).permutation(n)
    positions = sorted(int(p) for p in order[:held])
    samples = [dataset.read(p) for p in positions]
    return Split(tuple(positions), tuple(s.index for s in samples), tuple(s.scene_seed for s in samples),
                 tuple(sorted(int(p) for p in order[held:])), seed)


@dataclass(frozen=True, eq=False)
class TuplePool:
    """Stacked pools of W workspaces: points (W, N, dim), q and g (W, P, dof), cost (W, P); float32.

    With successors (``training.model.successors``): successor (W, P, dof) rad, the next grid cell or roadmap
    vertex on a shortest path from q to g, and step (W, P) rad its distance (0: none)."""

    points: np.ndarray
    q: np.ndarray
    g: np.ndarray
    cost: np.ndarray
    workspace_indices: np.ndarray
    successor: np.ndarray | None = None
    step: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.points)

    def mean_cost(self) -> float:
        return float(self.cost.mean(dtype=np.float64))


def draw_tuples(sample: WorkspaceSample, count: int, rng: np.random.Generator,
                successors: GridSuccessors | RoadmapSuccessors | None = None) -> tuple[np.ndarray, ...]:
    """``count`` uniformly drawn (q, g, cost) with finite cost from one workspace (with replacement); with
    ``successors`` also each tuple's shortest-path successor and step length (see TuplePool)."""
    goals, configurations = np.nonzero(np.isfinite(sample.costs))  # (goal number, configuration index) pairs
    if len(goals) == 0:
        raise TrainingError(f"workspace {sample.index} has no finite cost-to-go label")
    pick = rng.integers(0, len(goals), count)
    goal_numbers, config_indices = goals[pick], configurations[pick]
    q = sample.configurations[config_indices]
    g = sample.configurations[sample.goal_indices[goal_numbers]]
    drawn = (q.astype(np.float32), g.astype(np.float32),
             sample.costs[goal_numbers, config_indices].astype(np.float32))
    if successors is None:
        return drawn
    successor, step = successors.successors(sample.configurations, sample.costs, goal_numbers, config_indices)
    return (*drawn, successor.astype(np.float32), step.astype(np.float32))


def _rng(seed: int, *key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def build_pools(dataset: LabelDataset, selections: dict[str, Iterable[int]], count: int, seed: int,
                epoch: int, successors: GridSuccessors | RoadmapSuccessors | None = None) -> dict[str, TuplePool]:
    """One streaming pass: a TuplePool of ``count`` tuples per workspace for each named set of positions
    (with ``successors``: also their shortest-path successors, except for "heldout").

    The name "heldout" draws a pool independent of ``epoch`` (fixed evaluation tuples); others are per epoch.
    """
    wanted = {name: set(positions) for name, positions in selections.items()}
    parts: dict[str, list] = {name: [] for name in wanted}
    for position, sample in enumerate(dataset):
        for name, positions in wanted.items():
            if position in positions:
                key = (_HELDOUT_POOL, sample.index) if name == "heldout" else (_TRAIN_POOL, epoch, sample.index)
                lookup = None if name == "heldout" else successors
                drawn = draw_tuples(sample, count, _rng(seed, *key), lookup)
                parts[name].append((sample.points_m.astype(np.float32), *drawn[:3], sample.index, *drawn[3:]))
    pools = {}
    for name, rows in parts.items():
        if not rows:
            raise TrainingError(f"no workspaces for the {name} set")
        shapes = {r[0].shape for r in rows}
        if len(shapes) != 1:
            raise TrainingError(f"workspaces hold point clouds of different shapes {sorted(shapes)}; expected one")
        points, q, g, cost, indices, *ahead = (np.stack(column) for column in zip(*rows, strict=True))
        pools[name] = TuplePool(points, q, g, cost, indices, *ahead)
    return pools


def sample_batch(pool: TuplePool, workspaces: int, tuples: int, rng: np.random.Generator,
                 points: int | None = None, goal_tuples: int = 0) -> tuple[np.ndarray, ...]:
    """A step's batch: ``workspaces`` random pool workspaces (distinct when possible) x ``tuples`` random tuples.

    ``points``: a random subset of that many points per workspace (the paper subsamples; None: all N).
    ``goal_tuples``: the last that many tuples of each workspace become (g, g, 0) for one of its pool goals,
    which teaches f(g, g) = 0 (uniform label draws almost never hit q = g).
    Returns points (W, N or points, dim), q, g (W, T, dof), cost (W, T); for a pool with successors also
    successor (W, T, dof) and step (W, T).
    """
    if not 0 <= goal_tuples <= tuples:
        raise TrainingError(f"goal tuples per workspace must be in [0, {tuples}]; got {goal_tuples}")
    chosen = rng.choice(len(pool), size=workspaces, replace=workspaces > len(pool))
    picks = rng.integers(0, pool.cost.shape[1], (workspaces, tuples))
    rows = chosen[:, None]
    clouds = pool.points[chosen]
    if points is not None and points < clouds.shape[1]:
        subset = np.argsort(rng.random(clouds.shape[:2]), axis=1)[:, :points]
        clouds = np.take_along_axis(clouds, subset[:, :, None], axis=1)
    q, g, cost = pool.q[rows, picks], pool.g[rows, picks], pool.cost[rows, picks]
    if goal_tuples:
        q[:, tuples - goal_tuples:] = g[:, tuples - goal_tuples:]
        cost[:, tuples - goal_tuples:] = 0.0
    if pool.successor is None:
        return clouds, q, g, cost
    successor, step = pool.successor[rows, picks], pool.step[rows, picks]
    if goal_tuples:
        step[:, tuples - goal_tuples:] = 0.0  # a goal tuple has no successor
    return clouds, q, g, cost, successor, step
