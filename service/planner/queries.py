"""Far-apart start/goal pairs in a scene: both FCL-free, at least a summed joint distance apart (the service's random
scenes and the benchmarks draw their queries with this; the distance of each robot: service.scenes.query_min_l1_rad)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from service.planner.scene import PlanningScene


def far_apart_pairs(scene: PlanningScene, count: int, rng: np.random.Generator, min_l1_rad: float,
                    keep: Callable[[np.ndarray], bool] | None = None,
                    max_draws: int = 20_000) -> list[tuple[np.ndarray, np.ndarray]]:
    """Up to ``count`` (start, goal) pairs (dof,) rad drawn uniformly in the joint limits, two per draw: kept when
    at least ``min_l1_rad`` apart (Σ|Δq|), both FCL-free and ``keep(q)`` for the (2, dof) draw (if given). Fewer
    when ``max_draws`` draws did not yield enough."""
    pairs: list[tuple[np.ndarray, np.ndarray]] = []
    for _ in range(max_draws):
        if len(pairs) == count:
            break
        q = scene.robot.sample_configurations(rng, 2)
        if np.abs(q[0] - q[1]).sum() < min_l1_rad or scene.exact.check(q).any():
            continue
        if keep is not None and not keep(q):
            continue
        pairs.append((q[0], q[1]))
    return pairs
