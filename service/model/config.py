"""The c2g-HOF model's shape: shared by training (torch) and the serving runtime (numpy + ONNX Runtime).

Configuration features φ(q) (feature_dim per configuration): a bounded joint j maps to
(q_j - centre_j) / half_range_j in [-1, 1]; a continuous joint to (cos q_j, sin q_j), so costs are
periodic across ±π. The RBF input is x = [φ(q), φ(g)] (input_dim = 2 * feature_dim).

Generated per workspace by the encoder (PointNet over points / point_scale_m, max-pooled, then HOF
layers): K centres c (K, input_dim) and inverse widths s (K, input_dim) > 0. Kernels
a_k = exp(-1/2 Σ_d ((x_d - c_kd) s_kd)^2). Shared head: h1 = relu(a W1 + b1), h2 = relu(h1 W2 + b2),
f = cost_scale * softplus(h2 · w3 + b3) >= 0 (rad).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class ModelConfig:
    """Sizes and normalisation of one robot's model. Lengths in m, angles in rad."""

    robot: str
    dof: int
    continuous: tuple[bool, ...]
    lower_rad: tuple[float, ...]
    upper_rad: tuple[float, ...]
    point_dim: int
    kernels: int = 64
    points_expected: int = 2048
    point_scale_m: float = 1.0
    encoder_widths: tuple[int, ...] = (64, 128, 256)
    hof_widths: tuple[int, ...] = (256, 256)
    head_widths: tuple[int, ...] = (128, 64)
    min_inverse_width: float = 1e-3

    @property
    def feature_dim(self) -> int:
        return sum(2 if c else 1 for c in self.continuous)

    @property
    def input_dim(self) -> int:
        return 2 * self.feature_dim

    def to_dict(self) -> dict:
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, raw: dict) -> ModelConfig:
        tuples = ("continuous", "lower_rad", "upper_rad", "encoder_widths", "hof_widths", "head_widths")
        return cls(**{k: tuple(v) if k in tuples else v for k, v in raw.items()})
