"""Queries for scene families: goals whose tool point lies inside or behind the passage, starts elsewhere.

Candidates are drawn uniformly within the joint limits in batches, kept where the tool point (the last link
frame's origin; x, y for planar2) falls in one of the family's goal or start regions and the fast checker finds
them free; pairs then need FCL-free ends, different regions, at least ``min_l1_rad`` of joint motion and, with
a grid, one grid component (so every query is solvable). Families without regions use ``far_apart_queries``.
"""

from __future__ import annotations

import numpy as np

from benchmarks.queries import Grid, far_apart_queries
from service.planner import PlanningScene
from service.robots.world import tool_points
from service.scenes import FamilyScene, query_min_l1_rad

BATCH = 4096  # configurations drawn per batch
POOL_TARGET = 200  # candidates per region before pairing stops drawing


def _pools(scene: PlanningScene, regions, rng: np.random.Generator, family: FamilyScene,
           max_batches: int) -> list[list[np.ndarray]]:
    """Fast-checker-free configurations per region (a list of (dof,) arrays for each region)."""
    pools: list[list[np.ndarray]] = [[] for _ in regions]
    for _ in range(max_batches):
        if min(len(p) for p in pools) >= POOL_TARGET:
            break
        q = scene.robot.sample_configurations(rng, BATCH)
        where = family.region_of(tool_points(scene.robot, q, scene.workspace.dim), regions)
        keep = where >= 0
        q, where = q[keep], where[keep]
        free = ~scene.fast.check(q)
        for config, k in zip(q[free], where[free], strict=True):
            if len(pools[k]) < POOL_TARGET:
                pools[k].append(config)
    return pools


def passage_queries(scene: PlanningScene, family: FamilyScene, count: int, rng: np.random.Generator,
                    grid: Grid | None = None, min_l1_rad: float | None = None, max_batches: int = 40,
                    max_pairs: int = 5000) -> list[tuple[np.ndarray, np.ndarray]]:
    """Up to ``count`` (start, goal) pairs (dof,) rad for ``family``'s scene (see the module docstring); fewer
    when the regions yield too few candidates in ``max_batches`` batches or ``max_pairs`` tries."""
    if not family.goal_regions:
        return far_apart_queries(scene, count, rng, grid)
    threshold = query_min_l1_rad(scene.robot.name, passages=True) if min_l1_rad is None else min_l1_rad
    goal_pools = _pools(scene, family.goal_regions, rng, family, max_batches)
    start_pools = _pools(scene, family.start_regions, rng, family, max_batches)
    goal_regions = [k for k, pool in enumerate(goal_pools) if pool]
    pairs: list[tuple[np.ndarray, np.ndarray]] = []
    for _ in range(max_pairs):
        if len(pairs) == count or not goal_regions:
            break
        k = goal_regions[int(rng.integers(len(goal_regions)))]
        starts = [j for j, pool in enumerate(start_pools) if pool and family.start_regions[j] != family.goal_regions[k]]
        if not starts:
            goal_regions.remove(k)
            continue
        j = starts[int(rng.integers(len(starts)))]
        goal = goal_pools[k][int(rng.integers(len(goal_pools[k])))]
        start = start_pools[j][int(rng.integers(len(start_pools[j])))]
        if np.abs(goal - start).sum() < threshold or scene.exact.check(np.stack([start, goal])).any():
            continue
        if grid is not None:
            cells = [grid.nearest_free_cell(x) for x in (start, goal)]
            if grid.components[cells[0]] != grid.components[cells[1]]:
                continue
        pairs.append((start, goal))
    return pairs
