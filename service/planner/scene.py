"""A planning scene: one robot in one workspace with its checkers and (optionally) the generated weights.

Build it once per workspace and plan many queries in it (the service caches scenes by workspace id).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from service.collision import CollisionOptions, FastCollisionChecker, FCLCollisionChecker
from service.collision.distance_grid import GridSamples
from service.model.runtime import C2GRuntime, GeneratedWeights
from service.planner.roadmap_repair import LaterEdgePass, SceneRoadmap, scene_roadmap
from service.robots import RobotModel
from service.workspace import Workspace


@dataclass
class PlanningScene:
    """robot, workspace, fast (batched, conservative) and FCL (exact) checkers, the model and its weights.

    ``encode_ms`` is the time the encoder took for this workspace (0 without a model). ``roadmap``: the robot's
    roadmap being invalidated for this workspace (``service.planner.roadmap_repair``), None when the robot ships
    none or ``roadmap=False``.
    """

    robot: RobotModel
    workspace: Workspace
    fast: FastCollisionChecker
    exact: FCLCollisionChecker
    runtime: C2GRuntime | None
    weights: GeneratedWeights | None
    encode_ms: float = 0.0
    build_ms: float = 0.0
    roadmap: SceneRoadmap | None = None

    @classmethod
    def build(cls, robot: RobotModel, workspace: Workspace, runtime: C2GRuntime | None = None,
              collision: CollisionOptions | None = None, roadmap: bool = True,
              weights: GeneratedWeights | None = None, encode_ms: float = 0.0,
              grid_samples: GridSamples | None = None,
              roadmap_edges: tuple[np.ndarray, np.ndarray] | LaterEdgePass | None = None) -> PlanningScene:
        """Checkers for ``workspace``, with a runtime the encoder's weights for its points (or ``weights`` given,
        generated earlier by that runtime's model in ``encode_ms``), and with ``roadmap`` the robot's roadmap (if it
        ships one) invalidated for it in the background. ``grid_samples``: the fast checker's clearance grid
        sampled earlier for this workspace (FastCollisionChecker); ``roadmap_edges``: the roadmap's edge pass done
        earlier for it (statuses, counts) or being done elsewhere (``LaterEdgePass``; see ``SceneRoadmap``)."""

        started = time.perf_counter()
        fast = FastCollisionChecker(robot, workspace, collision, grid_samples=grid_samples)
        exact = FCLCollisionChecker(robot, workspace, collision)
        build_ms = (time.perf_counter() - started) * 1e3
        if runtime is None:
            weights, encode_ms = None, 0.0
        elif weights is None:
            started = time.perf_counter()
            weights = runtime.encode(workspace.points_m)
            encode_ms = (time.perf_counter() - started) * 1e3
        return cls(robot, workspace, fast, exact, runtime, weights, encode_ms, build_ms,
                   scene_roadmap(robot, workspace, roadmap_edges) if roadmap else None)

    @property
    def has_model(self) -> bool:
        return self.runtime is not None and self.weights is not None

    def collides(self, q: np.ndarray) -> bool:
        """FCL's answer for one validated configuration q (dof,) rad. The compiled fast checker is asked first (it
        never calls free what FCL calls colliding, and costs microseconds where FCL costs about a millisecond)."""
        if self.fast.compiled and not self.fast.check_validated(q[None])[0]:
            return False
        return bool(self.exact.check_validated(q[None])[0])

    def check_counts(self) -> dict[str, int]:
        return {"fast": int(self.fast.checks), "fcl": int(self.exact.checks)}
