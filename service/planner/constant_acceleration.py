"""A path timed by TOPP-RA's grid velocities, with constant path acceleration between grid points.

TOPP-RA gives the path velocity ṡ at each grid point s_i; between two of them the path acceleration is constant
(u_i = (ṡ_{i+1}² - ṡ_i²) / (2 (s_{i+1} - s_i))), as toppra's ``ParametrizeConstAccel`` times it. That class evaluates
its samples one by one in a Python loop (about 1 ms per thousand); this one does the same arithmetic in one
vectorised pass (tests/service/planner/test_constant_acceleration.py compares both).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


class ConstantAccelerationTiming:
    """``path(s, order)`` (s in [grid[0], grid[-1]] -> (n, dof)) timed by ``path_velocities`` (G,) ≥ 0 at ``grid``
    (G,) increasing: positions, velocities and accelerations at any times in [0, ``duration``] s."""

    def __init__(self, path: Callable[..., np.ndarray], grid: np.ndarray, path_velocities: np.ndarray) -> None:
        self.path = path
        self.grid = np.asarray(grid, dtype=float)
        self.path_velocities = np.asarray(path_velocities, dtype=float)
        steps = np.diff(self.grid)
        pairs = self.path_velocities[:-1] + self.path_velocities[1:]
        if len(self.grid) < 2 or np.any(steps <= 0) or np.any(pairs <= 0) or np.any(self.path_velocities < 0):
            raise ValueError("expected an increasing grid of at least 2 points and path velocities >= 0, no two "
                             "neighbours both 0")
        self.accelerations = (self.path_velocities[1:] ** 2 - self.path_velocities[:-1] ** 2) / (2 * steps)
        self.grid_times = np.concatenate([[0.0], np.cumsum(2 * steps / pairs)])

    @property
    def duration(self) -> float:
        """Seconds from the first grid point to the last."""
        return float(self.grid_times[-1])

    def path_state(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Path position s, velocity ṡ and acceleration s̈ (each (n,)) at ``times`` (n,) s."""
        times = np.asarray(times, dtype=float)
        piece = np.clip(np.searchsorted(self.grid_times, times, side="right") - 1, 0, len(self.accelerations) - 1)
        tau = times - self.grid_times[piece]
        speed, acceleration = self.path_velocities[piece], self.accelerations[piece]
        position = np.minimum(self.grid[piece] + speed * tau + 0.5 * acceleration * tau * tau, self.grid[-1])
        return position, speed + acceleration * tau, acceleration

    def positions(self, times: np.ndarray) -> np.ndarray:
        """Joint positions (n, dof) rad at ``times`` (n,) s."""
        return self.path(self.path_state(times)[0])

    def derivatives(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint velocities (n, dof) rad/s and accelerations (n, dof) rad/s² at ``times`` (n,) s."""
        return self._derivatives(*self.path_state(times))

    def state(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions (n, dof) rad, velocities (n, dof) rad/s and accelerations (n, dof) rad/s² at ``times``."""
        s, s_dot, s_ddot = self.path_state(times)
        return self.path(s), *self._derivatives(s, s_dot, s_ddot)

    def _derivatives(self, s: np.ndarray, s_dot: np.ndarray, s_ddot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        first = self.path(s, 1)
        return first * s_dot[:, None], self.path(s, 2) * (s_dot ** 2)[:, None] + first * s_ddot[:, None]
