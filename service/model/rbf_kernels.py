"""Compiled (numba: nopython, nogil, cached) cost-to-go of one configuration, with or without ∂f/∂q, for loops that
evaluate one point at a time (the descent's rollout and candidate ranking). The readable reference is
``C2GRuntime._evaluate`` (batched numpy), which ``tests/service/model/test_rbf_kernels.py`` holds equal within float32
tolerance; the precision split is the same: features, kernel exponents and the chain rule through the kernels in
float64, the shared layers in float32. ``cost_row`` runs the same forward pass as ``cost_and_gradient_row`` (the same
float operations in the same order), so its cost is identical to the bit.

``terms`` (built by ``rbf_terms`` once per workspace and goal): projection (dof, F), phase (F,), periodic (F,) bool,
projection_t (F, dof), quadratic_q (2 F, K), goal_log (K,) (the goal's half of the kernel exponents plus the offset),
backward_q (K, 2 F), W1 (K, H1), b1 (H1,), W2 (H1, H2), b2 (H2,), w3 (H2,), W1T, W2T (float32), b3, cost_scale.

``scratch`` (built by ``row_scratch`` for one ``terms`` shape; a caller that evaluates many rows passes one, so that
no row allocates): angles, phi (F,), kernels (K,), kernels32 (K,) float32, hidden1 (H1,), hidden2 (H2,),
d_pre2 (H2,), d_pre1 (H1,), d_kernels (K,) float32, both (2 F,).

``cost_rows_into`` evaluates many configurations at once (the descent's candidate ranking): its kernel exponents and
both shared layers are matrix products (BLAS, about twice as fast as the rows one by one at 50 gen3 candidates), so
its costs equal ``cost_row_into``'s within float32 rounding, not to the bit (the layers sum in another order).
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
def row_scratch(terms):
    """The ``scratch`` tuple of ``cost_row_into`` and ``cost_and_gradient_row_into`` for ``terms``."""
    f, kernels_count, h1, h2 = terms[1].shape[0], terms[5].shape[0], terms[7].shape[1], terms[9].shape[1]
    return (np.empty(f), np.empty(f), np.empty(kernels_count), np.empty(kernels_count, dtype=np.float32),
            np.empty(h1, dtype=np.float32), np.empty(h2, dtype=np.float32), np.empty(h2, dtype=np.float32),
            np.empty(h1, dtype=np.float32), np.empty(kernels_count, dtype=np.float32), np.empty(2 * f))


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


@njit(cache=True, nogil=True, inline="always")
def _forward(q, terms, scratch):
    """The forward pass for q (dof,): features, kernels and both hidden layers into ``scratch``; the logit."""
    projection, phase, periodic, quadratic_q, goal_log = terms[0], terms[1], terms[2], terms[4], terms[5]
    W1, b1, W2, b2, w3, b3 = terms[7], terms[8], terms[9], terms[10], terms[11], terms[14]
    angles, phi, kernels, kernels32, hidden1, hidden2 = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4], \
        scratch[5]
    dof, f, kernels_count = projection.shape[0], phase.shape[0], goal_log.shape[0]
    for c in range(f):
        value = phase[c]
        for d in range(dof):
            value += q[d] * projection[d, c]
        angles[c] = value
        phi[c] = math.sin(value) if periodic[c] else value
    kernels[:] = goal_log
    for c in range(f):  # c outer, the contiguous k inner: each exponent still sums its terms in c order
        square, value = phi[c] * phi[c], phi[c]
        for k in range(kernels_count):
            kernels[k] += square * quadratic_q[c, k] + value * quadratic_q[f + c, k]
    for k in range(kernels_count):
        kernels[k] = math.exp(max(kernels[k], -80.0))
        kernels32[k] = kernels[k]
    _layer(kernels32, W1, b1, hidden1)
    _layer(hidden1, W2, b2, hidden2)
    logit32 = np.float32(0.0)
    for j in range(hidden2.shape[0]):
        logit32 += hidden2[j] * w3[j]
    return float(logit32) + b3


@njit(cache=True, nogil=True, inline="always")
def _softplus_cost(logit, cost_scale):
    """cost_scale · log(1 + e^logit), without overflow."""
    return cost_scale * (max(logit, 0.0) + math.log1p(math.exp(-abs(logit))))


@njit(cache=True, nogil=True)
def cost_row_into(q, terms, scratch):
    """f(q, g) (rad) for q (dof,) and the goal folded into ``terms``, without the backward pass (``scratch`` from
    ``row_scratch``): ``cost_and_gradient_row_into``'s cost, to the bit."""
    return _softplus_cost(_forward(q, terms, scratch), terms[15])


@njit(cache=True, nogil=True)
def cost_and_gradient_row_into(q, terms, gradient, scratch):
    """f(q, g) (rad) for q (dof,) and the goal folded into ``terms``; ∂f/∂q is written into gradient (dof,)
    (``scratch`` from ``row_scratch``)."""
    projection, periodic, projection_t, backward_q, w3, W1T, W2T, cost_scale = (terms[0], terms[2], terms[3],
                                                                               terms[6], terms[11], terms[12],
                                                                               terms[13], terms[15])
    angles, phi, kernels, hidden1, hidden2, d_pre2, d_pre1, d_kernels, both = (scratch[0], scratch[1], scratch[2],
                                                                               scratch[4], scratch[5], scratch[6],
                                                                               scratch[7], scratch[8], scratch[9])
    logit = _forward(q, terms, scratch)
    cost = _softplus_cost(logit, cost_scale)
    dof, f, kernels_count = projection.shape[0], phi.shape[0], kernels.shape[0]
    d_logit = np.float32(cost_scale / (1.0 + math.exp(-logit)))
    for j in range(d_pre2.shape[0]):
        d_pre2[j] = d_logit * w3[j]
    _back(d_pre2, hidden2, W2T, d_pre1)
    _back(d_pre1, hidden1, W1T, d_kernels)
    both[:] = 0.0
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


@njit(cache=True, nogil=True)
def cost_row(q, terms):
    """``cost_row_into`` with its own scratch: f(q, g) (rad) for one q (dof,)."""
    return cost_row_into(q, terms, row_scratch(terms))


@njit(cache=True, nogil=True)
def cost_and_gradient_row(q, terms, gradient):
    """``cost_and_gradient_row_into`` with its own scratch: f(q, g) (rad) for q (dof,), ∂f/∂q into gradient (dof,)."""
    return cost_and_gradient_row_into(q, terms, gradient, row_scratch(terms))


@njit(cache=True, nogil=True)
def rows_scratch(terms, rows):
    """The ``scratch`` of ``cost_rows_into`` for up to ``rows`` configurations: powers (rows, 2 F) = (φ², φ),
    exponents (rows, K), kernels32 (rows, K) float32, hidden1 (rows, H1), hidden2 (rows, H2) float32."""
    f, kernels_count, h1, h2 = terms[1].shape[0], terms[5].shape[0], terms[7].shape[1], terms[9].shape[1]
    return (np.empty((rows, 2 * f)), np.empty((rows, kernels_count)),
            np.empty((rows, kernels_count), dtype=np.float32), np.empty((rows, h1), dtype=np.float32),
            np.empty((rows, h2), dtype=np.float32))


@njit(cache=True, nogil=True)
def cost_rows_into(q, count, terms, scratch, out):
    """f(q_r, g) (rad) for the first ``count`` rows of q (≥ count, dof) into out[:count] (``scratch`` from
    ``rows_scratch`` for at least ``count`` rows): the forward pass of ``cost_row_into`` with the kernel exponents
    and both shared layers as matrix products over the rows (float64, then float32 as there)."""
    projection, phase, periodic, quadratic_q, goal_log = terms[0], terms[1], terms[2], terms[4], terms[5]
    W1, b1, W2, b2, w3, b3, cost_scale = terms[7], terms[8], terms[9], terms[10], terms[11], terms[14], terms[15]
    if count == 0:
        return
    powers, exponents, kernels32, hidden1, hidden2 = (scratch[0][:count], scratch[1][:count], scratch[2][:count],
                                                      scratch[3][:count], scratch[4][:count])
    dof, f = projection.shape[0], phase.shape[0]
    for r in range(count):
        for c in range(f):
            value = phase[c]
            for d in range(dof):
                value += q[r, d] * projection[d, c]
            phi = math.sin(value) if periodic[c] else value
            powers[r, c], powers[r, f + c] = phi * phi, phi
    np.dot(powers, quadratic_q, exponents)
    for r in range(count):
        for k in range(goal_log.shape[0]):
            kernels32[r, k] = math.exp(max(exponents[r, k] + goal_log[k], -80.0))
    np.dot(kernels32, W1, hidden1)
    for r in range(count):
        for j in range(b1.shape[0]):
            hidden1[r, j] = max(hidden1[r, j] + b1[j], np.float32(0.0))
    np.dot(hidden1, W2, hidden2)
    for r in range(count):
        logit32 = np.float32(0.0)
        for j in range(b2.shape[0]):
            logit32 += max(hidden2[r, j] + b2[j], np.float32(0.0)) * w3[j]
        out[r] = _softplus_cost(float(logit32) + b3, cost_scale)
