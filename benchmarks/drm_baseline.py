"""The ``drm`` baseline: the dataset labeller's cached roadmap (``service.roadmap.roadmap``), invalidated for the
scene's obstacles with certified bounds (``invalidate_roadmap``), then per query start and goal appended and joined
to their nearest free roadmap vertices and to each other by edges checked the same way (compiled, ``extend_validity``),
Dijkstra (scipy) from start to goal, and the path validated with FCL before it is returned.

Leven and Hutchinson's dynamic roadmap: everything independent of the obstacles (the roadmap, its self and table
checks, the link spheres at every vertex) is computed once per robot and cached; a scene only removes what its
obstacles block. ``build_ms`` (reported apart, like the PRM's build) is that invalidation.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from service.collision.motion import MotionResolution
from service.planner.roadmap_repair import query_roadmap, roadmap_path, robot_roadmap
from service.planner.scene import PlanningScene
from service.planner.validation import first_invalid_edge
from service.roadmap.cache import default_cache_dir, load_or_build_roadmap
from service.roadmap.roadmap import RoadmapSpec
from service.roadmap.validity import DRMOptions, invalidate_roadmap


class DynamicRoadmap:
    """The robot's shipped roadmap (its folder's ``roadmap.npz``, the one the planner repairs with) when ``spec``
    is None and it ships one, else the cached roadmap of ``spec`` (default ``RoadmapSpec()``; built first when
    missing from ``cache_dir``, default ``$C2G_CACHE_DIR``), with the edges and vertices ``scene``'s obstacles
    block removed; ``solve(start, goal, seconds)`` -> waypoints
    (T, dof) rad or None.

    ``fcl_rejections`` counts paths refused because FCL found a collision the certified checks did not (they are
    conservative, so it should stay 0; such a query returns None rather than an unchecked path).
    """

    def __init__(self, scene: PlanningScene, spec: RoadmapSpec | None = None, cache_dir: Path | None = None,
                 options: DRMOptions | None = None) -> None:
        self.scene, self.options = scene, options or DRMOptions()
        shipped = robot_roadmap(scene.robot) if spec is None else None
        if shipped is not None:  # the roadmap the planner's repair uses
            self.roadmap, self.cache_info = shipped, {"path": roadmap_path(scene.robot).name, "built": False}
        else:
            self.roadmap, self.cache_info = load_or_build_roadmap(scene.robot, spec or RoadmapSpec(),
                                                                  cache_dir or default_cache_dir(os.environ))
        began = time.perf_counter()
        self.validity = invalidate_roadmap(scene.robot, self.roadmap, scene.workspace, self.options)
        self.build_ms = (time.perf_counter() - began) * 1e3
        self.fcl_rejections = 0

    def solve(self, start: np.ndarray, goal: np.ndarray, seconds: float) -> np.ndarray | None:
        del seconds  # the query is a bounded amount of work
        ends = np.stack([start, goal]).astype(float)
        if self.scene.fast.check_validated(ends).any():  # the roadmap's vertices are self/table-free; these need it
            return None
        found = query_roadmap(self.scene.robot, self.roadmap, self.validity, ends[:1], ends[1])
        if found is None:
            return None
        path = found[1]
        if first_invalid_edge(self.scene, path, MotionResolution(adaptive=False)) is not None:
            self.fcl_rejections += 1
            return None
        return path
