"""Seeded random scenes for the viewer and for trying the API: a workspace of the robot's scene family and a
far-apart start and goal in it (``POST /scenes/random``)."""

from __future__ import annotations

import numpy as np

from service.app.planning import create_workspace, workspace_response
from service.app.requests import OBSTACLE_SPECS, RandomSceneRequest, WorkspaceSpec
from service.app.schemas import RandomSceneResponse
from service.app.state import ServiceState
from service.errors import C2GError, InvalidWorkspaceError
from service.planner import PlanningScene
from service.planner.queries import far_apart_pairs
from service.scenes import query_min_l1_rad, random_workspace

MAX_DRAWS = 5000


class NoQueryFoundError(C2GError):
    """No free, far-apart start and goal were found in a random scene."""


def obstacles_spec(primitives) -> dict[str, list[dict]]:
    """The workspace body (``{boxes, spheres, ...}``, the API's form) of generated primitives (circles: 2-D spheres)."""
    lists: dict[str, list[dict]] = {key: [] for key in OBSTACLE_SPECS}
    for p in primitives:
        if p.api_key not in lists:
            raise InvalidWorkspaceError(f"a generated {type(p).__name__} has no API form; expected "
                                        f"{', '.join(OBSTACLE_SPECS)}")
        lists[p.api_key].append(p.to_api())
    return {key: items for key, items in lists.items() if items}


def far_apart_query(scene: PlanningScene, rng: np.random.Generator, min_l1_rad: float) -> tuple[np.ndarray, ...]:
    """A (start, goal) pair (dof,) rad that FCL calls free, at least ``min_l1_rad`` apart (Σ|Δq|)."""
    pairs = far_apart_pairs(scene, 1, rng, min_l1_rad, max_draws=MAX_DRAWS)
    if pairs:
        return pairs[0]
    raise NoQueryFoundError(f"no free start and goal at least {min_l1_rad:.3g} rad apart in {MAX_DRAWS} draws; "
                            f"expected a scene with free space (try another seed)")


def random_scene(state: ServiceState, request: RandomSceneRequest) -> RandomSceneResponse:
    """Generate the seeded scene, cache it like a posted workspace, and draw a query with the same seed."""
    robot = state.robot(request.robot)
    obstacles = obstacles_spec(random_workspace(robot.name, request.seed).primitives)
    resolved = create_workspace(state, robot.name, WorkspaceSpec.model_validate(obstacles))
    min_l1 = query_min_l1_rad(robot.name)
    with resolved.entry.borrow() as scene:
        start, goal = far_apart_query(scene, np.random.default_rng(request.seed), min_l1)
    return RandomSceneResponse(robot=robot.name, seed=request.seed, obstacles=obstacles,
                               workspace=workspace_response(resolved), start=start.tolist(), goal=goal.tolist(),
                               min_distance_rad=min_l1)
