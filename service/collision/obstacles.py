"""The obstacle set of a workspace, as the collision checkers see it, with exact clearance queries."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from service.workspace import Workspace, signed_distance_to_primitives

_CULL_ABOVE_PRIMITIVES = 8
"""With more primitives than this, clearance_within evaluates each only near itself."""


class ObstacleSet:
    """Obstacles of ``workspace``: its primitives when it has them, else its points as spheres.

    ``dim`` is 2 for a top-view planar workspace (obstacles live in the z = 0 plane), else 3.
    """

    def __init__(self, workspace: Workspace, point_radius_m: float) -> None:
        self.workspace = workspace
        self.dim = workspace.dim
        self.primitives = tuple(workspace.primitives)
        self.point_radius_m = float(point_radius_m)
        self.points_m = np.asarray(workspace.points_m, dtype=float)
        self.uses_primitives = bool(self.primitives)
        self._tree = None if self.uses_primitives else cKDTree(self.points_m)

    def clearance(self, centres: np.ndarray) -> np.ndarray:
        """Signed distance (M,) in metres from centres (M, dim) to the nearest obstacle surface."""
        if centres.shape[0] == 0:
            return np.empty(0)
        if self.uses_primitives:
            return signed_distance_to_primitives(self.primitives, centres)
        distances, _ = self._tree.query(centres, k=1)
        return distances - self.point_radius_m

    def clearance_within(self, centres: np.ndarray, band_m: float) -> np.ndarray:
        """Like ``clearance`` but values at or beyond ``band_m`` may be returned as ``band_m``.

        With many primitives each is evaluated only at the centres within its bounding sphere plus ``band_m``
        (elsewhere it is at least ``band_m`` away), so the cost grows with the primitives' reach, not with
        primitives × centres."""
        if self.uses_primitives and (len(self.primitives) <= _CULL_ABOVE_PRIMITIVES or len(centres) == 0):
            return np.minimum(self.clearance(centres), band_m)
        if self.uses_primitives:
            out = np.full(len(centres), float(band_m))
            tree = cKDTree(centres)
            for primitive in self.primitives:
                near = tree.query_ball_point(primitive.center_m, primitive.bounding_radius_m + band_m)
                if near:
                    near = np.asarray(near, dtype=np.intp)
                    out[near] = np.minimum(out[near], primitive.signed_distance(centres[near]))
            return out
        distances, _ = self._tree.query(centres, k=1, distance_upper_bound=band_m + self.point_radius_m)
        return np.minimum(distances - self.point_radius_m, band_m)
