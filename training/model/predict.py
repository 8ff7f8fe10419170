"""Predicted cost-to-go of a torch C2GNet for a dataset workspace: every stored configuration to each of its goals."""

from __future__ import annotations

import numpy as np
import torch

from training.dataset.reader import WorkspaceSample
from training.model.network import C2GNet

CHUNK_TUPLES = 65_536  # tuples per head evaluation


def predict_costs(model: C2GNet, sample: WorkspaceSample, device: str = "cpu") -> np.ndarray:
    """Predicted cost (M, V) rad from every stored configuration to each of the sample's M goals."""
    with torch.no_grad():
        points = torch.from_numpy(np.asarray(sample.points_m, np.float32))[None].to(device)
        centres, inverse_widths = model.encoder(points)
        configurations = torch.from_numpy(np.asarray(sample.configurations, np.float32)).to(device)
        phi_q = model.features(configurations)  # (V, F)
        phi_g = model.features(configurations[torch.from_numpy(sample.goal_indices.astype(np.int64))])  # (M, F)
        v, f = phi_q.shape
        per_chunk = max(1, CHUNK_TUPLES // v)
        rows = []
        for start in range(0, len(phi_g), per_chunk):
            goals = phi_g[start:start + per_chunk]
            x = torch.cat([phi_q.expand(len(goals), v, f), goals[:, None].expand(len(goals), v, f)], dim=-1)
            rows.append(model.head(x, centres.expand(len(goals), -1, -1), inverse_widths.expand(len(goals), -1, -1)))
        return torch.cat(rows).cpu().numpy()
