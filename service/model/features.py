"""Configuration features φ(q) and their Jacobian, in numpy (see service.model.config)."""

from __future__ import annotations

import numpy as np

from service.model.config import ModelConfig


def configuration_features(config: ModelConfig, q: np.ndarray) -> np.ndarray:
    """φ(q) (B, feature_dim) for q (B, dof) in rad: bounded joints scaled to [-1, 1], continuous (cos, sin)."""
    lower, upper = np.asarray(config.lower_rad), np.asarray(config.upper_rad)
    columns = []
    for j, continuous in enumerate(config.continuous):
        if continuous:
            columns += [np.cos(q[:, j]), np.sin(q[:, j])]
        else:
            centre, half = (upper[j] + lower[j]) / 2, (upper[j] - lower[j]) / 2
            columns.append((q[:, j] - centre) / half)
    return np.stack(columns, axis=1)


def feature_jacobian(config: ModelConfig, q: np.ndarray) -> np.ndarray:
    """∂φ/∂q (B, feature_dim, dof): each feature depends on one joint."""
    jacobian = np.zeros((q.shape[0], config.feature_dim, config.dof))
    lower, upper = np.asarray(config.lower_rad), np.asarray(config.upper_rad)
    row = 0
    for j, continuous in enumerate(config.continuous):
        if continuous:
            jacobian[:, row, j] = -np.sin(q[:, j])
            jacobian[:, row + 1, j] = np.cos(q[:, j])
            row += 2
        else:
            jacobian[:, row, j] = 2.0 / (upper[j] - lower[j])
            row += 1
    return jacobian
