"""Cost-to-go functions the descent follows: the learned c2g model, or the joint-space distance (greedy control).

Both take q (B, dof) rad (continuous joints may lie beyond ±π) and one goal g (dof,) rad and return costs
(B,) rad, and with ``cost_and_gradient`` also ∂f/∂q (B, dof).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from service.model.rbf_kernels import cost_row, rbf_terms
from service.model.runtime import C2GRuntime, GeneratedWeights


def wrapped_difference(q: np.ndarray, g: np.ndarray, continuous: np.ndarray) -> np.ndarray:
    """g - q (…, dof), with continuous joints taken the short way round (in [-π, π))."""
    delta = np.asarray(g, dtype=np.float64) - q
    if continuous.any():  # in place where continuous (a masked ufunc: cheaper than boolean indexing, same values)
        np.subtract(np.mod(delta + np.pi, 2 * np.pi), np.pi, out=delta, where=continuous)
    return delta


def goal_lift(near: np.ndarray, goal: np.ndarray, continuous: np.ndarray) -> np.ndarray:
    """The goal (dof,) with each continuous joint moved by the multiple of 2π that brings it nearest ``near``
    (dof,): exactly ``goal`` where no turn is needed, so a path ending here ends on the goal, not next to it."""
    lift = np.array(goal, dtype=np.float64)
    if continuous.any():
        np.add(lift, 2 * np.pi * np.rint((near - lift) / (2 * np.pi)), out=lift, where=continuous)
    return lift


class CostToGo(Protocol):
    name: str

    def cost(self, q: np.ndarray, g: np.ndarray) -> np.ndarray: ...

    def cost_at(self, q: np.ndarray, g: np.ndarray) -> float: ...

    def cost_and_gradient(self, q: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


class LearnedCost:
    """The c2g-HOF model's f(q, g) for one workspace's generated weights."""

    name = "c2g"

    def __init__(self, runtime: C2GRuntime, weights: GeneratedWeights) -> None:
        self.runtime, self.weights = runtime, weights
        self._terms: tuple[bytes, tuple] | None = None

    def compiled_terms(self, g: np.ndarray) -> tuple:
        """The model folded with goal g (dof,) for ``service.model.rbf_kernels`` (cached for the last goal)."""
        key = np.asarray(g, dtype=float).tobytes()
        cached = self._terms  # one read: a plan on another thread may replace it meanwhile
        if cached is None or cached[0] != key:
            cached = (key, rbf_terms(self.runtime, self.weights, g))
            self._terms = cached
        return cached[1]

    def cost(self, q: np.ndarray, g: np.ndarray) -> np.ndarray:
        return self.runtime.cost(self.weights, q, g)

    def cost_at(self, q: np.ndarray, g: np.ndarray) -> float:
        """f(q, g) (rad) for one q (dof,) by the compiled kernel, forward pass only (``cost`` within float32
        tolerance)."""
        return float(cost_row(np.ascontiguousarray(q, dtype=float), self.compiled_terms(g)))

    def cost_and_gradient(self, q: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.runtime.cost_and_gradient(self.weights, q, g)


class JointDistanceCost:
    """‖g - q‖₂ with continuous joints wrapped: what a planner without learning would follow."""

    name = "greedy"

    def __init__(self, continuous: np.ndarray) -> None:
        self.continuous = np.asarray(continuous, dtype=bool)

    def cost(self, q: np.ndarray, g: np.ndarray) -> np.ndarray:
        return np.linalg.norm(wrapped_difference(q, g, self.continuous), axis=-1)

    def cost_at(self, q: np.ndarray, g: np.ndarray) -> float:
        """f(q, g) (rad) for one q (dof,)."""
        return float(np.linalg.norm(wrapped_difference(q, g, self.continuous)))

    def cost_and_gradient(self, q: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        delta = wrapped_difference(q, g, self.continuous)
        norm = np.linalg.norm(delta, axis=-1)
        return norm, -delta / np.maximum(norm, 1e-12)[:, None]
