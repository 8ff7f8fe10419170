"""Loss curves of a run: RUN/loss.csv (step, train_loss, heldout_rmse) and its plot RUN/loss.png.

train_loss: mean training MSE (rad²) over the steps since the previous row (nan in the step-0 row);
heldout_rmse: RMSE (rad) on the fixed held-out tuples after ``step`` updates.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

LOSS_CSV = "loss.csv"
LOSS_PNG = "loss.png"
HEADER = ("step", "train_loss", "heldout_rmse")


def read_rows(run_dir: Path) -> list[tuple[int, float, float]]:
    path = Path(run_dir) / LOSS_CSV
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return [(int(r["step"]), float(r["train_loss"]), float(r["heldout_rmse"])) for r in csv.DictReader(f)]


def write_rows(run_dir: Path, rows: list[tuple[int, float, float]]) -> None:
    with (Path(run_dir) / LOSS_CSV).open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(HEADER)
        writer.writerows((step, f"{train:.8g}", f"{heldout:.8g}") for step, train, heldout in rows)


def append_row(run_dir: Path, step: int, train_loss: float, heldout_rmse: float) -> None:
    path = Path(run_dir) / LOSS_CSV
    if not path.exists():
        write_rows(run_dir, [])
    with path.open("a", newline="") as f:
        csv.writer(f).writerow((step, f"{train_loss:.8g}", f"{heldout_rmse:.8g}"))


def truncate_after(run_dir: Path, step: int) -> None:
    """Drop rows logged after ``step`` (a run resumed from an earlier checkpoint logs them again)."""
    write_rows(run_dir, [r for r in read_rows(run_dir) if r[0] <= step])


def plot_curves(run_dir: Path) -> Path:
    """RUN/loss.png: training RMSE (√ of the logged MSE) and held-out RMSE against step, log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_rows(run_dir)
    figure, axes = plt.subplots(figsize=(7, 4))
    train = [(s, math.sqrt(t)) for s, t, _ in rows if math.isfinite(t)]
    if train:
        axes.plot(*zip(*train, strict=True), label="train RMSE (since previous row)")
    axes.plot([r[0] for r in rows], [r[2] for r in rows], "o-", markersize=3, label="held-out RMSE")
    axes.set_yscale("log")
    axes.set_xlabel("step")
    axes.set_ylabel("cost-to-go RMSE (rad)")
    axes.grid(True, which="both", alpha=0.3)
    axes.legend()
    figure.tight_layout()
    path = Path(run_dir) / LOSS_PNG
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path
