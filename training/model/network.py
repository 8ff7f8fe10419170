"""The c2g-HOF network in torch, following ``service.model.config`` exactly (the runtime reproduces it in numpy).

Shapes: points (B, N, point_dim) m; q, g (B, T, dof) rad; x = [φ(q), φ(g)] (B, T, input_dim); centres and
inverse widths (B, K, input_dim); cost (B, T) rad.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from service.model.config import ModelConfig
from service.robots import load_robot
from service.scenes import model_kernels

INITIAL_INVERSE_WIDTH = 2.0  # at input_dim 8 (planar2, arm3); features span [-1, 1]
REFERENCE_INPUT_DIM = 8


def initial_inverse_width(input_dim: int) -> float:
    """Starting inverse width, scaled by sqrt(8 / input_dim) so that the typical kernel exponent at
    initialisation, about s² · input_dim / 3, is the same for every robot (gen3's 22 inputs would
    otherwise start with kernels near 1e-15). Exactly INITIAL_INVERSE_WIDTH for planar2 and arm3."""
    return INITIAL_INVERSE_WIDTH * math.sqrt(REFERENCE_INPUT_DIM / input_dim)


def model_config_for(robot_name: str, kernels: int | None = None, **sizes) -> ModelConfig:
    """The ModelConfig of a robot of the model stores: its joint kinds and limits, workspace dimension and kernel
    count (``kernels``, else its scenes.json's ``model_kernels``: service.scenes.model_kernels).

    ``sizes`` overrides other ModelConfig fields (encoder_widths, hof_widths, head_widths, ...).
    """
    robot = load_robot(robot_name)
    limits = robot.joint_limits_rad
    return ModelConfig(robot=robot_name, dof=robot.dof, continuous=tuple(bool(c) for c in robot.continuous_joints),
                       lower_rad=tuple(float(v) for v in limits[:, 0]),
                       upper_rad=tuple(float(v) for v in limits[:, 1]), point_dim=int(robot.workspace_dim),
                       kernels=int(kernels if kernels is not None else model_kernels(robot_name)),
                       point_scale_m=1.0, **sizes)


def configuration_features(config: ModelConfig, q: torch.Tensor) -> torch.Tensor:
    """φ(q) (..., feature_dim) for q (..., dof) rad; identical to ``service.model.features.configuration_features``."""
    columns = []
    for j, continuous in enumerate(config.continuous):
        if continuous:
            columns += [torch.cos(q[..., j]), torch.sin(q[..., j])]
        else:
            lower, upper = config.lower_rad[j], config.upper_rad[j]
            columns.append((q[..., j] - (upper + lower) / 2) / ((upper - lower) / 2))
    return torch.stack(columns, dim=-1)


def _mlp(widths: tuple[int, ...], first: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in widths:
        layers += [nn.Linear(first, width), nn.ReLU()]
        first = width
    return nn.Sequential(*layers)


class PointNetHOF(nn.Module):
    """Points (B, N, point_dim) m -> (centres (B, K, input_dim), inverse_widths (B, K, input_dim) > 0).

    A shared per-point MLP (encoder_widths, ReLU) on points / point_scale_m, max-pooled over N, then the HOF
    layers (hof_widths, ReLU) and a linear layer to 2 K input_dim numbers. Export-friendly: no data-dependent
    control flow, N may vary.
    """

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.kernels, self.input_dim = config.kernels, config.input_dim
        self.point_scale_m, self.min_inverse_width = float(config.point_scale_m), float(config.min_inverse_width)
        self.point_mlp = _mlp(config.encoder_widths, config.point_dim)
        self.hof = _mlp(config.hof_widths, config.encoder_widths[-1])
        self.parameters_out = nn.Linear(config.hof_widths[-1], 2 * config.kernels * config.input_dim)
        self._initialise_output()

    def _initialise_output(self) -> None:
        """Start with centres spread uniformly over [-1, 1]^input_dim and widths near initial_inverse_width."""
        k, d = self.kernels, self.input_dim
        with torch.no_grad():
            self.parameters_out.weight.mul_(0.1)
            centres = torch.rand(k, d) * 2 - 1
            raw = math.log(math.expm1(initial_inverse_width(d) - self.min_inverse_width))  # softplus⁻¹
            self.parameters_out.bias.copy_(torch.cat([centres.reshape(-1), torch.full((k * d,), raw)]))

    def forward(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        features = self.point_mlp(points / self.point_scale_m)  # (B, N, encoder_widths[-1])
        encoding = torch.amax(features, dim=1)  # (B, encoder_widths[-1])
        out = self.parameters_out(self.hof(encoding)).reshape(-1, 2, self.kernels, self.input_dim)
        return out[:, 0], F.softplus(out[:, 1]) + self.min_inverse_width


class CostHead(nn.Module):
    """Shared layers after the kernels: x (B, T, input_dim), centres, inverse widths (B, K, input_dim) -> (B, T)."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.hidden1 = nn.Linear(config.kernels, config.head_widths[0])
        self.hidden2 = nn.Linear(config.head_widths[0], config.head_widths[1])
        self.output = nn.Linear(config.head_widths[1], 1)
        self.register_buffer("cost_scale", torch.tensor(1.0, dtype=torch.float32))
        with torch.no_grad():  # softplus(bias) = 1: an untrained head predicts about cost_scale, the mean cost
            self.output.bias.fill_(math.log(math.e - 1))

    def activations(self, x: torch.Tensor, centres: torch.Tensor, inverse_widths: torch.Tensor) -> torch.Tensor:
        """a (B, T, K): a_k = exp(-1/2 Σ_d ((x_d - c_kd) s_kd)^2).

        Expanded as Σ s² x² - 2 Σ s² c x + Σ s² c² (three matmuls, no (B, T, K, D) tensor): about 10x faster to
        train than the direct form and equal to it within float32 rounding (clamped at 0 against cancellation).
        """
        s2 = inverse_widths.square()  # (B, K, D)
        exponent = (x.square() @ s2.transpose(1, 2) - 2 * (x @ (s2 * centres).transpose(1, 2))
                    + (s2 * centres.square()).sum(dim=-1)[:, None])  # (B, T, K)
        return torch.exp(-0.5 * exponent.clamp_min(0.0))

    def forward(self, x: torch.Tensor, centres: torch.Tensor, inverse_widths: torch.Tensor) -> torch.Tensor:
        a = self.activations(x, centres, inverse_widths)
        hidden = torch.relu(self.hidden2(torch.relu(self.hidden1(a))))
        return self.cost_scale * F.softplus(self.output(hidden)[..., 0])


class C2GNet(nn.Module):
    """c2g-HOF: ``forward(points (B, N, dim) m, q (B, T, dof) rad, g (B, T, dof) rad) -> cost (B, T) rad``."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        if len(config.head_widths) != 2:
            raise ValueError(f"head_widths must hold two widths (hidden1, hidden2); got {config.head_widths}")
        if not config.encoder_widths or not config.hof_widths:
            raise ValueError("encoder_widths and hof_widths must each hold at least one width")
        self.config = config
        self.encoder = PointNetHOF(config)
        self.head = CostHead(config)

    def features(self, q: torch.Tensor) -> torch.Tensor:
        return configuration_features(self.config, q)

    def forward(self, points: torch.Tensor, q: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        centres, inverse_widths = self.encoder(points)
        x = torch.cat([self.features(q), self.features(g)], dim=-1)
        return self.head(x, centres, inverse_widths)
