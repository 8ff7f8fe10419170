"""Random demo scenes and queries for a robot, built from its ``/robots/{name}`` description alone."""

from __future__ import annotations

import math
import random
from typing import Any

from c2g_client.models import RobotInfo


def random_obstacles(robot: RobotInfo, rng: random.Random, count: int = 6) -> dict[str, Any]:
    """Obstacles around the arm, clear of its base: circles (planar robots, {"spheres"} with 2-D centres) or
    boxes on the table (3-D robots, {"boxes"}). Metres."""
    if robot.workspace_dim == 2:
        spheres = []
        for _ in range(count):
            radius, angle = rng.uniform(0.4, 0.95), rng.uniform(-math.pi, math.pi)
            spheres.append({"center": [radius * math.cos(angle), radius * math.sin(angle)],
                            "radius": rng.uniform(0.04, 0.1)})
        return {"spheres": spheres}
    boxes = []
    for _ in range(count):
        radius, angle = rng.uniform(0.45, 0.8), rng.uniform(-math.pi, math.pi)
        size = [rng.uniform(0.05, 0.15), rng.uniform(0.05, 0.15), rng.uniform(0.1, 0.4)]
        boxes.append({"center": [radius * math.cos(angle), radius * math.sin(angle), size[2] / 2],
                      "size": size, "yaw": rng.uniform(-math.pi, math.pi)})
    return {"boxes": boxes}


def random_configuration(robot: RobotInfo, rng: random.Random) -> list[float]:
    """A configuration (dof,) rad drawn uniformly within the joint limits."""
    return [rng.uniform(lower, upper) for lower, upper in robot.joint_limits_rad]
