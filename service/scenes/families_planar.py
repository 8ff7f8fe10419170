"""Narrow-passage scenes for the 2-link planar arm (links 0.5 + 0.5 m, capsule radius 0.03 m, top view).

``circle_gaps``: clusters of small overlapping circles form a thin fence on a ring 0.78-0.85 m from the base
with 2-4 gaps of 0.12-0.15 m (a link is 0.06 m wide). The elbow (0.5 m out) stays inside, so the forearm must
thread a gap, nearly radially, to put the tool point outside. (A thicker ring, or one nearer the elbow, cuts the
pockets beyond the gaps off from the rest of C-space altogether: withdrawing the forearm through a gap then needs
a 35-45 degree slant.) Goal regions are discs at the reach (1.0 m) beyond each gap; start regions are the other
gaps' discs and a disc inside the ring. Metres and radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from service.workspace.primitives import Circle

__all__ = ["PlanarFamilyScene", "circle_gaps"]



@dataclass(frozen=True)
class PlanarFamilyScene:
    circles: tuple[Circle, ...]
    goal_regions: tuple[Circle, ...]
    start_regions: tuple[Circle, ...]


def _gap_bearings(count: int, rng: np.random.Generator, min_separation_rad: float) -> np.ndarray:
    for _ in range(1000):
        bearings = np.sort(rng.uniform(0.0, 2.0 * math.pi, count))
        spacing = np.diff(np.concatenate([bearings, bearings[:1] + 2.0 * math.pi]))
        if spacing.min() >= min_separation_rad:
            return bearings
    return np.arange(count) * 2.0 * math.pi / count + rng.uniform(0.0, 2.0 * math.pi)  # evenly spaced fallback


def circle_gaps(rng: np.random.Generator, gap_min_m: float = 0.12, gap_max_m: float = 0.15) -> PlanarFamilyScene:
    """A ring of circle clusters around the base with 2-4 gaps of ``gap_min_m``-``gap_max_m`` (see module)."""
    radius = float(rng.uniform(0.03, 0.035))
    ring = float(rng.uniform(0.78, 0.85))
    gaps = _gap_bearings(int(rng.integers(2, 5)), rng, min_separation_rad=1.2)
    widths = rng.uniform(gap_min_m, gap_max_m, len(gaps))
    # Angle between the centres of the two circles flanking a gap of width w: chord w + 2 radius.
    half_open = np.arcsin((widths + 2 * radius) / (2 * ring))
    circles: list[Circle] = []
    for k in range(len(gaps)):
        begin = gaps[k] + half_open[k]
        end = gaps[(k + 1) % len(gaps)] - half_open[(k + 1) % len(gaps)]
        if end <= begin:
            end += 2.0 * math.pi
        # Centres at most 1.2 radii apart along the arc: neighbours overlap, no leak between them.
        count = max(2, math.ceil((end - begin) * ring / (1.2 * radius)) + 1)
        for phi in np.linspace(begin, end, count):
            circles.append(Circle(center_m=(ring * math.cos(phi), ring * math.sin(phi)), radius_m=radius))
    # Free tool points outside the ring lie 0.9-1.0 m out (the forearm must be nearly radial to pass a gap).
    beyond = tuple(Circle(center_m=(math.cos(b), math.sin(b)), radius_m=0.12) for b in gaps)
    inside = Circle(center_m=(0.0, 0.0), radius_m=ring - radius - 0.05)
    return PlanarFamilyScene(tuple(circles), beyond, (*beyond, inside))
