"""Stage 2: every edge of a path checked with FCL at the validation resolution."""

from __future__ import annotations

import time

import numpy as np

from service.collision.motion import MotionResolution, check_motions_validated
from service.planner.scene import PlanningScene


class ValidationDeadline(Exception):
    """The deadline passed before every edge was checked; the path must not be returned."""


def first_invalid_edge(scene: PlanningScene, waypoints: np.ndarray, resolution: MotionResolution,
                       deadline: float | None = None) -> int | None:
    """Index k of the first edge waypoints[k] -> waypoints[k + 1] that collides under FCL, else None.

    Edges are checked in order, each from one end to the other, so the prefix before k is certified.
    Raises ValidationDeadline when ``deadline`` (perf_counter s) passes between edges.
    """
    for k in range(len(waypoints) - 1):
        if deadline is not None and time.perf_counter() > deadline:
            raise ValidationDeadline(f"validated {k} of {len(waypoints) - 1} edges before the deadline")
        if check_motions_validated(scene.exact, waypoints[k:k + 1], waypoints[k + 1:k + 2], resolution)[0]:
            return k
    return None
