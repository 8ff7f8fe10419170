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


@njit(cache=True, nogil=True, inline="always")
def _layer(x, weights, bias, out):
    """out = relu(x @ weights + bias) for x (n,), weights (n, m), bias (m,), all float32."""
    out[:] = bias
    for i in range(weights.shape[0]):
        value = x[i]
        if value != 0.0:
            for j in range(weights.shape[1]):
                out[j] += value * weights[i, j]
    for j in range(out.shape[0]):
        out[j] = max(out[j], np.float32(0.0))


@njit(cache=True, nogil=True, inline="always")
def _back(d_out, active, weights_t, out):
    """out = (d_out * (active > 0)) @ weights_t for d_out, active (m,), weights_t (m, n), all float32."""
    out[:] = 0.0
    for j in range(weights_t.shape[0]):
        if active[j] > 0.0:
            value = d_out[j]
            for i in range(weights_t.shape[1]):
                out[i] += value * weights_t[j, i]


@njit(cache=True, nogil=True)
def cost_and_gradient_row(q, terms, gradient):
    """f(q, g) (rad) for q (dof,) and the goal folded into ``terms``; ∂f/∂q is written into gradient (dof,)."""
    (projection, phase, periodic, projection_t, quadratic_q, goal_log, backward_q, W1, b1, W2, b2, w3, W1T, W2T, b3,
     cost_scale) = terms
    dof, f, kernels_count = projection.shape[0], phase.shape[0], goal_log.shape[0]
    angles, phi = np.empty(f), np.empty(f)
    for c in range(f):
        value = phase[c]
        for d in range(dof):
            value += q[d] * projection[d, c]
        angles[c] = value
        phi[c] = math.sin(value) if periodic[c] else value
    kernels, kernels32 = np.empty(kernels_count), np.empty(kernels_count, dtype=np.float32)
    for k in range(kernels_count):
        value = goal_log[k]
        for c in range(f):
            value += phi[c] * phi[c] * quadratic_q[c, k] + phi[c] * quadratic_q[f + c, k]
        kernels[k] = math.exp(max(value, -80.0))
        kernels32[k] = kernels[k]
    hidden1, hidden2 = np.empty(W1.shape[1], dtype=np.float32), np.empty(W2.shape[1], dtype=np.float32)
    _layer(kernels32, W1, b1, hidden1)
    _layer(hidden1, W2, b2, hidden2)
    logit32 = np.float32(0.0)
    for j in range(hidden2.shape[0]):
        logit32 += hidden2[j] * w3[j]
    logit = float(logit32) + b3
    cost = cost_scale * (max(logit, 0.0) + math.log1p(math.exp(-abs(logit))))
    d_logit = np.float32(cost_scale / (1.0 + math.exp(-logit)))
    d_pre2 = d_logit * w3
    d_pre1, d_kernels = np.empty(hidden1.shape[0], dtype=np.float32), np.empty(kernels_count, dtype=np.float32)
    _back(d_pre2, hidden2, W2T, d_pre1)
    _back(d_pre1, hidden1, W1T, d_kernels)
    both = np.zeros(2 * f)
    for k in range(kernels_count):
        d_log = float(d_kernels[k]) * kernels[k]
        for c in range(2 * f):
            both[c] += d_log * backward_q[k, c]
    for d in range(dof):
        gradient[d] = 0.0
    for c in range(f):
        d_feature = (both[c] - phi[c] * both[f + c]) * (math.cos(angles[c]) if periodic[c] else 1.0)
        for d in range(dof):
            gradient[d] += d_feature * projection_t[c, d]
    return cost
