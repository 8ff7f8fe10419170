"""The fast checker's answers settled by FCL: exact flags at close to the fast checker's cost.

The fast checker never calls free a configuration that FCL calls colliding, but it calls some free ones colliding
(its sphere covers reach beyond the meshes). ``SettledChecker`` asks it first and hands FCL only the
configurations it flags, so its answers equal FCL's: a planner on it loses none of the free space.
"""

from __future__ import annotations

import numpy as np

from service.collision.fast_checker import FastCollisionChecker
from service.collision.fcl_checker import FCLCollisionChecker


class SettledChecker:
    """A ConfigurationChecker (service.collision.motion) whose flags equal ``exact``'s; ``settled`` counts the
    configurations handed to FCL."""

    batched = True

    def __init__(self, fast: FastCollisionChecker, exact: FCLCollisionChecker) -> None:
        self.fast, self.exact, self.robot = fast, exact, fast.robot
        self.settled = 0

    def check_validated(self, q: np.ndarray) -> np.ndarray:
        """Colliding flags (B,) for q (B, dof) rad: the fast checker's, its colliding ones re-checked by FCL."""
        colliding = np.array(self.fast.check_validated(q), dtype=bool)
        flagged = np.flatnonzero(colliding)
        if flagged.size:
            self.settled += int(flagged.size)
            colliding[flagged] = self.exact.check_validated(q[flagged])
        return colliding

    def any_colliding_validated(self, q: np.ndarray) -> bool:
        """Whether any of q (B, dof) collides under FCL, FCL asked in order only where the fast checker flags,
        stopping at the first it confirms."""
        for index in np.flatnonzero(self.fast.check_validated(q)):
            self.settled += 1
            if self.exact.check_validated(q[index:index + 1])[0]:
                return True
        return False
