"""Compiled (numba: nopython, nogil, cached) cost-to-go and gradient of one configuration, for loops that evaluate
one point at a time (the descent's rollout). The readable reference is ``C2GRuntime._evaluate`` (batched numpy), which
``tests/service/model/test_rbf_kernels.py`` holds equal within float32 tolerance; the precision split is the same:
features, kernel exponents and the chain rule through the kernels in float64, the shared layers in float32.

``terms`` (built by ``rbf_terms`` once per workspace and goal): projection (dof, F), phase (F,), periodic (F,) bool,
projection_t (F, dof), quadratic_q (2 F, K), goal_log (K,) (the goal's half of the kernel exponents plus the offset),
backward_q (K, 2 F), W1 (K, H1), b1 (H1,), W2 (H1, H2), b2 (H2,), w3 (H2,), W1T, W2T (float32), b3, cost_scale.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def rbf_terms(runtime, weights, goal: np.ndarray) -> tuple:
    """The ``terms`` tuple of ``cost_and_gradient_row`` for ``runtime`` (a C2GRuntime), one workspace's generated
    ``weights`` and goal (dof,) rad."""
    features, head = runtime._features, runtime.head
    phi, _ = features.features(np.asarray(goal, dtype=float)[None])
    goal_log = (np.concatenate([phi * phi, phi], axis=1) @ weights._quadratic_g + weights._offset)[0]
    return (np.ascontiguousarray(features.projection), np.ascontiguousarray(features.phase),
            np.ascontiguousarray(features.periodic), np.ascontiguousarray(features.projection_t),
            np.ascontiguousarray(weights._quadratic_q), np.ascontiguousarray(goal_log),
            np.ascontiguousarray(weights._backward_q), *(np.ascontiguousarray(getattr(head, k)) for k in
                                                         ("W1", "b1", "W2", "b2", "w3", "W1T", "W2T")),
            float(head.b3), float(head.cost_scale))


@njit(cache=True, nogil=True)
def cost_and_gradient_row(q, terms, gradient):
    """f(q, g) (rad) for q (dof,) and the goal folded into ``terms``; ∂f/∂q is written into gradient (dof,)."""
    (projection, phase, periodic, projection_t, quadratic_q, goal_log, backward_q, W1, b1, W2, b2, w3, W1T, W2T, b3,
     cost_scale) = terms
    f = phase.shape[0]
    angles = q @ projection + phase
    phi = np.where(periodic, np.sin(angles), angles)
    quadratic = np.concatenate((phi * phi, phi))
    kernels = np.exp(np.maximum(quadratic @ quadratic_q + goal_log, -80.0))
    hidden1 = np.maximum(kernels.astype(np.float32) @ W1 + b1, np.float32(0.0))
    hidden2 = np.maximum(hidden1 @ W2 + b2, np.float32(0.0))
    logit = float(hidden2 @ w3) + b3
    cost = cost_scale * (max(logit, 0.0) + math.log1p(math.exp(-abs(logit))))
    d_logit = np.float32(cost_scale / (1.0 + math.exp(-logit)))
    d_pre2 = (d_logit * w3) * (hidden2 > 0.0)
    d_pre1 = (d_pre2 @ W2T) * (hidden1 > 0.0)
    d_log = (d_pre1 @ W1T).astype(np.float64) * kernels
    both = d_log @ backward_q
    d_features = (both[:f] - phi * both[f:]) * np.where(periodic, np.cos(angles), 1.0)
    gradient[:] = d_features @ projection_t
    return cost
