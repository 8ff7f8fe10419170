"""Dynamic-roadmap labels: a cached roadmap invalidated per workspace with certified bounds, then Dijkstra.

The invalidation (``service.roadmap.validity``) is shared with the planner's roadmap repair and the ``drm``
benchmark row; here a workspace adds vertices of its own in its family's goal regions, draws goals, and runs
Dijkstra from them.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.sparse.csgraph import dijkstra

from service.roadmap.roadmap import Roadmap, obstacle_free_checker, vertex_sphere_centres
from service.roadmap.validity import (
    DRMOptions,
    KernelObstacles,
    invalidate_roadmap,
    obstacle_vertex_pass,
    workspace_obstacles,
)
from service.robots import RobotModel
from service.workspace import Workspace
from training.dataset.goals import GoalPreference, draw_goal_indices
from training.dataset.labels import WorkspaceLabels
from training.dataset.prm_labels import PREFERRED_VERTEX_FACTOR


def sample_region_vertices(robot: RobotModel, obstacles: KernelObstacles, prefer: GoalPreference, count: int,
                           rng: np.random.Generator, options: DRMOptions, batch: int = 8192,
                           max_batches: int = 200) -> np.ndarray:
    """Up to ``count`` uniform samples (n, dof) that ``prefer`` flags, free of self, table and obstacles."""
    checker = obstacle_free_checker(robot)
    kept, have = [], 0
    for _ in range(max_batches):
        if have >= count:
            break
        q = robot.sample_configurations(rng, batch)
        q = q[prefer(q)]
        if len(q):
            q = q[~checker.check_validated(q)]
        if len(q):
            q = q[obstacle_vertex_pass(vertex_sphere_centres(checker, q), robot, obstacles, options)[1]]
        kept.append(q)
        have += len(q)
    return np.concatenate(kept)[:count] if kept else np.empty((0, robot.dof))


def label_drm(robot: RobotModel, roadmap: Roadmap, workspace: Workspace, options: DRMOptions,
              rng: np.random.Generator, prefer: GoalPreference | None = None,
              preferred_share: float = 0.0) -> WorkspaceLabels:
    """Dynamic-roadmap cost-to-go labels of ``workspace``; deterministic given ``rng``.

    Configurations are the roadmap's V vertices then X = PREFERRED_VERTEX_FACTOR x round(share x goals) extra
    vertices in the family's goal regions when ``prefer`` is given (X = 0 without ``preferred_share``; a workspace
    without ``prefer``, or regions that yield fewer, are padded with copies of vertex 0 marked not free), so every
    workspace of a dataset has V + X configurations.
    ``free`` marks those free in this workspace (costs inf elsewhere). Goals are drawn among the free ones
    (``preferred_share`` of them where ``prefer`` says), then Dijkstra runs from each.
    """
    start = time.perf_counter()
    obstacles = workspace_obstacles(robot, workspace, options)
    grid_seconds = time.perf_counter() - start
    # every workspace of a dataset with region goals has the same X, random ones too (all padding there)
    extra_count = PREFERRED_VERTEX_FACTOR * round(preferred_share * options.goals) if preferred_share > 0.0 else 0
    extra = None
    if prefer is not None and extra_count:
        start = time.perf_counter()
        extra = sample_region_vertices(robot, obstacles, prefer, extra_count, rng, options)
        region_seconds = time.perf_counter() - start
    validity = invalidate_roadmap(robot, roadmap, workspace, options, extra, obstacles)
    validity.stats["seconds"]["grid"] = grid_seconds
    if extra is not None:
        validity.stats["seconds"]["region_sampling"] = region_seconds
    count = len(validity.vertices)
    padding = len(roadmap.vertices) + extra_count - count
    configurations = np.concatenate([validity.vertices, np.repeat(roadmap.vertices[:1], padding, axis=0)])
    free = np.concatenate([validity.vertex_free, np.zeros(padding, dtype=bool)])
    candidates = np.flatnonzero(free)
    if len(candidates) < options.goals:
        raise ValueError(f"only {len(candidates)} roadmap vertices are free in this workspace; {options.goals} goals "
                         "requested: use a larger roadmap or fewer goals")
    preferred = None if prefer is None or preferred_share == 0.0 else prefer(configurations[candidates])
    goal_indices, preferred_goals = draw_goal_indices(candidates, options.goals, rng, preferred, preferred_share)
    start = time.perf_counter()
    graph = validity.graph()
    costs = np.full((options.goals, len(configurations)), np.inf, dtype=np.float32)
    costs[:, :count] = dijkstra((graph + graph.T).tocsr(), directed=True, indices=goal_indices)  # both ways: faster
    validity.stats["seconds"]["dijkstra"] = time.perf_counter() - start
    stats = {**validity.stats, "roadmap_index": roadmap.spec.index, "extra_vertices": count - len(roadmap.vertices),
             "preferred_goals": preferred_goals}
    return WorkspaceLabels(configurations=configurations, grid_shape=None, free=free, goal_indices=goal_indices,
                           costs=costs, stats=stats)
