"""Cover a robot's collision shapes with spheres and capsules for batched checking."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from service.robots.covers import shape_capsules

if TYPE_CHECKING:
    from service.robots.model import RobotModel


@dataclass(frozen=True, eq=False)
class RobotSpheres:
    """Spheres (S,) that together contain every collision shape of the robot.

    ``link_index`` (S,), ``centres_local_m`` (S, 3) in the link frame, ``radii_m`` (S,). Spheres are
    ordered by capsule; capsule c's axis end points are the centres of spheres ``first_of_capsule[c]``
    and ``last_of_capsule[c]`` (C,).
    """

    link_index: np.ndarray
    centres_local_m: np.ndarray
    radii_m: np.ndarray
    first_of_capsule: np.ndarray
    last_of_capsule: np.ndarray


@dataclass(frozen=True, eq=False)
class RobotCapsules:
    """Bounding capsules (C,) of the collision shapes: end points (C, 3) in link frames, radii (C,)."""

    link_index: np.ndarray
    a_local_m: np.ndarray
    b_local_m: np.ndarray
    radii_m: np.ndarray


def robot_capsules(robot: RobotModel) -> RobotCapsules:
    """One bounding capsule per primitive shape (exact for capsules and spheres, conservative otherwise), and for
    a mesh shape one zero-length capsule per sphere of its cover (service.robots.covers.shape_capsules)."""
    links, a, b, radii = shape_capsules(robot.shapes, robot.sphere_covers)
    return RobotCapsules(link_index=links, a_local_m=a, b_local_m=b, radii_m=radii)


def robot_spheres(capsules: RobotCapsules, overshoot_m: float) -> RobotSpheres:
    """Spheres along each capsule axis, spaced so their union contains the capsule.

    Spheres of radius R centred every s along an axis contain the capsule of radius r when
    R >= sqrt(r^2 + (s/2)^2); s is chosen so that R - r <= overshoot_m.
    """
    links, centres, radii, first, last = [], [], [], [], []
    total = 0
    for link, a, b, r in zip(capsules.link_index, capsules.a_local_m, capsules.b_local_m, capsules.radii_m,
                             strict=True):
        length = float(np.linalg.norm(b - a))
        max_spacing = 2.0 * np.sqrt((r + overshoot_m) ** 2 - r**2)
        count = 1 if length == 0 else int(np.ceil(length / max_spacing)) + 1
        spacing = 0.0 if count == 1 else length / (count - 1)
        t = np.linspace(0.0, 1.0, count)
        centres.append(a + (b - a) * t[:, None])
        radii.append(np.full(count, np.sqrt(r**2 + (spacing / 2.0) ** 2)))
        links.append(np.full(count, link, dtype=np.intp))
        first.append(total)
        last.append(total + count - 1)
        total += count
    return RobotSpheres(link_index=np.concatenate(links), centres_local_m=np.concatenate(centres),
                        radii_m=np.concatenate(radii), first_of_capsule=np.array(first, dtype=np.intp),
                        last_of_capsule=np.array(last, dtype=np.intp))


class LinkPointTransformer:
    """Maps link-frame points (S, 3) on links ``link_index`` (S,) to world coordinates, batched."""

    def __init__(self, link_index: np.ndarray, local_m: np.ndarray) -> None:
        self.count = len(link_index)
        self._groups = []
        for link in np.unique(link_index):
            index = np.flatnonzero(link_index == link)
            where = slice(index[0], index[-1] + 1) if np.all(np.diff(index) == 1) else index
            self._groups.append((int(link), where, local_m[index].T.copy()))

    def __call__(self, rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """World points (B, S, 3) for link frames rotations (B, L, 3, 3) and positions (B, L, 3)."""
        batch = rotations.shape[0]
        out = np.empty((batch, 3, self.count))
        for link, where, local_t in self._groups:  # (3B, 3) @ (3, S_l): one BLAS call per link
            rotated = (np.ascontiguousarray(rotations[:, link]).reshape(-1, 3) @ local_t).reshape(batch, 3, -1)
            out[:, :, where] = rotated + positions[:, link, :, None]
        return out.transpose(0, 2, 1)
