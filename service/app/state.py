"""Everything built once at start-up: robots, verified models, the workspace cache (and shared store), the plan
pool, metrics."""

from __future__ import annotations

import logging
from dataclasses import dataclass

from service.app.cache import WorkspaceCache
from service.app.metrics import ServiceMetrics
from service.app.model_store import ModelStore, load_model_store
from service.app.pool import PlanPool
from service.app.settings import ServiceSettings
from service.app.workspace_store import WorkspaceStore
from service.collision.warm_up import warm_up_checker_kernels
from service.errors import UnknownRobotError
from service.planner.descent import warm_up_descent
from service.planner.roadmap_repair import warm_up as roadmap_warm_up
from service.planner.shortcut import warm_up_shortcut
from service.planner.timing import warm_up as timing_warm_up
from service.robots import RobotModel, available_robot_names, load_robot
from service.threads import one_blas_thread

logger = logging.getLogger(__name__)

@dataclass
class ServiceState:
    settings: ServiceSettings
    robots: dict[str, RobotModel]
    models: ModelStore
    cache: WorkspaceCache
    pool: PlanPool
    metrics: ServiceMetrics
    store: WorkspaceStore | None = None
    """The shared workspace store (C2G_REDIS_URL), None for per-worker workspaces."""

    def robot(self, name: str) -> RobotModel:
        """The robot called ``name``; UnknownRobotError (→ 404) lists the valid names."""
        try:
            return self.robots[name]
        except KeyError:
            raise UnknownRobotError(name, tuple(self.robots)) from None

    def close(self) -> None:
        self.pool.shutdown()
        if self.store is not None:
            self.store.close()


def build_state(settings: ServiceSettings, metrics: ServiceMetrics) -> ServiceState:
    """Load every robot and verify the model store and the pinned versions (ModelStoreError names a bad file or
    the versions)."""
    logger.info("one BLAS thread per plan thread (%s)", ", ".join(one_blas_thread()))
    stores = settings.model_stores
    models = load_model_store(stores, expected=settings.expected_models)
    robots = {name: load_robot(name, stores) for name in available_robot_names(stores)}
    for robot in robots.values():  # compile the checker's and the roadmap repair's kernels now, not on a first plan
        logger.info("collision kernels of %s ready in %.2f s", robot.name, warm_up_checker_kernels(robot))
        logger.info("shortcut kernels of %s ready in %.2f s", robot.name, warm_up_shortcut(robot))
        if models.runtime(robot.name) is not None:
            logger.info("descent kernels of %s ready in %.2f s", robot.name,
                        warm_up_descent(robot, models.runtime(robot.name)))
        seconds = roadmap_warm_up(robot)
        if seconds is not None:
            logger.info("roadmap repair of %s ready in %.1f s", robot.name, seconds)
    logger.info("time parameterisation (toppra) ready in %.2f s", timing_warm_up())
    cache = WorkspaceCache(settings.cache_size, metrics.cache_hits.inc, metrics.cache_misses.inc,
                           settings.cache_max_points, settings.scene_copies)
    pool = PlanPool(settings.max_concurrent_plans, settings.retry_after_s, metrics.rejected.inc,
                    metrics.plans_in_flight.set, threads=settings.plan_threads or None,
                    spill_after_s=settings.plan_spill_ms / 1000.0, on_spill=metrics.spilled.inc)
    logger.info("plans run on %d threads (%d more for jobs that wait %.0f ms for one)", pool.threads,
                pool.slots - pool.threads, settings.plan_spill_ms)
    store = None
    if settings.redis_url is not None:
        store = WorkspaceStore(settings.redis_url.get_secret_value(), settings.workspace_ttl_s,
                               settings.store_max_record_bytes, settings.store_timeout_s, settings.retry_after_s)
        logger.info("workspaces shared through %s", store.name)
    return ServiceState(settings, robots, models, cache, pool, metrics, store)
