"""Narrow-passage scenes on a table for 3-D arms: bookshelf, cage, overhead bar, and a gap between two tall boxes.

Each builder takes the arm's ``ArmGeometry`` and a ``numpy.random.Generator`` and returns the scene's boxes and
the regions (boxes) where a query's tool point should lie: ``goal_regions`` inside or behind the passage,
``start_regions`` elsewhere (another compartment, the far side of the robot). A structure stands at a random
bearing θ around the base (the z axis); it is laid out in its local frame (u radial from the base, v tangential,
z up) and rotated by θ. Every box clears the base's keep-out cylinder. Metres and radians; table top z = 0.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from service.robots.world import tool_points
from service.workspace.primitives import Box

__all__ = ["ArmGeometry", "TableFamilyScene", "bookshelf", "cage", "overhead_bar", "tall_gap"]

PANEL_M = 0.02
"""Thickness of shelf boards, cage walls (m)."""
VERTICAL_AXIS_COS = 0.9
"""A joint axis within acos(0.9) = 26° of z turns about the vertical (a base yaw, not the shoulder)."""
LINK_RADIUS_MARGIN_M = 0.01
"""Added to the largest link radius, as the built-in robots' hand-set geometry has it."""


@dataclass(frozen=True)
class ArmGeometry:
    """What the table families scale with: the shoulder height and reach from it (m), the largest collision
    radius of a link (m; passages are sized from it) and the base keep-out radius (m)."""

    shoulder_z_m: float
    reach_m: float
    link_radius_m: float
    keepout_radius_m: float

    @classmethod
    def of_robot(cls, robot, keepout_radius_m: float, samples: int = 4096, seed: int = 0) -> ArmGeometry:
        """Derived from a RobotModel (any 3-D arm): the shoulder is the first actuated joint whose axis is not
        vertical at home (its height; 0 if there is none), the reach the farthest tool point (last link frame's
        origin) from it over ``samples`` random configurations, the link radius the largest bounding-capsule
        radius of a shape beyond the shoulder plus LINK_RADIUS_MARGIN_M (the built-in robots' hand-set values
        are within 5 mm of this rule)."""
        poses = robot.chain.link_poses(robot.home_configuration_rad[None])[0]
        shoulder_z, shoulder_link = 0.0, 0
        for joint in robot.parsed.joints:
            if joint.actuated_index is None:
                continue
            axis = poses[joint.parent_link_index, :3, :3] @ joint.origin[:3, :3] @ joint.axis
            if abs(axis[2]) < VERTICAL_AXIS_COS:
                shoulder_z, shoulder_link = max(0.0, float(poses[joint.child_link_index, 2, 3])), joint.child_link_index
                break
        q = robot.sample_configurations(np.random.default_rng(seed), samples)
        tips = tool_points(robot, q, 3)
        reach = float(np.linalg.norm(tips - np.array([0.0, 0.0, shoulder_z]), axis=1).max())
        radii = [shape.bounding_capsule()[2] for shape in robot.shapes if shape.link_index >= shoulder_link]
        link_radius = (max(radii) if radii else 0.0) + LINK_RADIUS_MARGIN_M
        return cls(shoulder_z_m=round(shoulder_z, 4), reach_m=round(reach, 4), link_radius_m=round(link_radius, 4),
                   keepout_radius_m=float(keepout_radius_m))


@dataclass(frozen=True)
class TableFamilyScene:
    boxes: tuple[Box, ...]
    goal_regions: tuple[Box, ...]
    start_regions: tuple[Box, ...]


class _Frame:
    """A structure's local frame: u along the bearing θ (radial from the base), v tangential, z up."""

    def __init__(self, bearing_rad: float) -> None:
        self.bearing = bearing_rad
        self.c, self.s = math.cos(bearing_rad), math.sin(bearing_rad)

    def box(self, u: float, v: float, z: float, su: float, sv: float, sz: float) -> Box:
        """A box centred at local (u, v, z) with local edge lengths (su, sv, sz)."""
        return Box(center_m=(u * self.c - v * self.s, u * self.s + v * self.c, z), size_m=(su, sv, sz),
                   yaw_rad=self.bearing)

    def span(self, u: tuple[float, float], v: tuple[float, float], z: tuple[float, float]) -> Box:
        """The box covering local u, v and z ranges (lo, hi)."""
        return self.box(0.5 * (u[0] + u[1]), 0.5 * (v[0] + v[1]), 0.5 * (z[0] + z[1]), u[1] - u[0], v[1] - v[0],
                        z[1] - z[0])


def _far_side(arm: ArmGeometry, bearing: float) -> Box:
    """A start region opposite the structure: the tool point 0.35-0.8 reach out, beside the shoulder in z."""
    frame = _Frame(bearing + math.pi)
    r = arm.reach_m
    return frame.span((0.35 * r, 0.8 * r), (-0.35 * r, 0.35 * r), (0.05, arm.shoulder_z_m + 0.5 * r))


def bookshelf(arm: ArmGeometry, rng: np.random.Generator) -> TableFamilyScene:
    """A shelf unit open towards the robot: a plinth, back and side panels, 2-3 levels of 1-2 compartments.
    Compartments are 2.0-2.6 link diameters high; goals inside one, starts in another or on the far side."""
    r, t = arm.reach_m, PANEL_M
    frame = _Frame(float(rng.uniform(0.0, 2.0 * math.pi)))
    front = float(rng.uniform(0.42, 0.52)) * r
    depth = float(rng.uniform(0.25, 0.32)) * r
    width = float(rng.uniform(0.6, 0.8)) * r
    levels, columns = int(rng.integers(2, 4)), int(rng.integers(1, 3))
    level_h = float(rng.uniform(2.0, 2.6)) * 2 * arm.link_radius_m
    floor = max(0.02, arm.shoulder_z_m + float(rng.uniform(-0.1, 0.05)) * r - 0.5 * level_h)
    top = floor + levels * (level_h + t)
    back, half = front + depth, 0.5 * width
    boxes = [frame.span((front, back), (-half, half), (0.0, floor)),  # plinth
             frame.span((back, back + t), (-half - t, half + t), (0.0, top)),  # back panel
             frame.span((front, back), (-half - t, -half), (0.0, top)),  # sides
             frame.span((front, back), (half, half + t), (0.0, top))]
    for level in range(1, levels + 1):  # boards above each level (the last is the top)
        z = floor + level * (level_h + t)
        boxes.append(frame.span((front, back), (-half, half), (z - t, z)))
    if columns == 2:
        boxes.append(frame.span((front, back), (-0.5 * t, 0.5 * t), (floor, top)))
    margin = 0.5 * arm.link_radius_m
    cells = []
    edges = np.linspace(-half, half, columns + 1)
    for level in range(levels):
        z0 = floor + level * (level_h + t)
        for lo, hi in itertools.pairwise(edges):
            cells.append(frame.span((front + margin, back - margin), (lo + t + margin, hi - t - margin),
                                    (z0 + margin, z0 + level_h - margin)))
    return TableFamilyScene(tuple(boxes), tuple(cells), (*cells, _far_side(arm, frame.bearing)))


def cage(arm: ArmGeometry, rng: np.random.Generator) -> TableFamilyScene:
    """A box on the table open on one side (towards the robot, or the top); goals inside, starts outside."""
    r, t = arm.reach_m, PANEL_M
    frame = _Frame(float(rng.uniform(0.0, 2.0 * math.pi)))
    front = float(rng.uniform(0.42, 0.52)) * r
    depth = float(rng.uniform(0.3, 0.4)) * r
    half = 0.5 * float(rng.uniform(0.5, 0.7)) * r
    open_top = bool(rng.integers(0, 2))
    height = (float(rng.uniform(0.25, 0.35)) if open_top else float(rng.uniform(0.45, 0.55))) * r
    back = front + depth
    boxes = [frame.span((back, back + t), (-half - t, half + t), (0.0, height)),
             frame.span((front - t, back), (-half - t, -half), (0.0, height)),
             frame.span((front - t, back), (half, half + t), (0.0, height))]
    if open_top:
        boxes.append(frame.span((front - t, front), (-half, half), (0.0, height)))
    else:
        boxes.append(frame.span((front - t, back + t), (-half - t, half + t), (height, height + t)))
    margin = 0.5 * arm.link_radius_m
    inside = frame.span((front + margin, back - margin), (-half + margin, half - margin), (0.03, height - margin))
    above = frame.span((front, back), (-half, half), (height + 0.1 * r, height + 0.35 * r))
    return TableFamilyScene(tuple(boxes), (inside,), (above, _far_side(arm, frame.bearing)))


def overhead_bar(arm: ArmGeometry, rng: np.random.Generator) -> TableFamilyScene:
    """A horizontal bar across the table on two posts, low enough that the arm must pass under it to reach
    the goals behind it; starts above the bar or on the far side."""
    r = arm.reach_m
    frame = _Frame(float(rng.uniform(0.0, 2.0 * math.pi)))
    at = float(rng.uniform(0.35, 0.48)) * r
    clearance = float(rng.uniform(1.8, 2.4)) * 2 * arm.link_radius_m  # table to bar underside
    bar, half = 0.05, 0.5 * float(rng.uniform(0.9, 1.2)) * r
    boxes = (frame.span((at - 0.5 * bar, at + 0.5 * bar), (-half, half), (clearance, clearance + bar)),
             frame.span((at - 0.5 * bar, at + 0.5 * bar), (-half - bar, -half), (0.0, clearance + bar)),
             frame.span((at - 0.5 * bar, at + 0.5 * bar), (half, half + bar), (0.0, clearance + bar)))
    behind = frame.span((at + bar, 0.9 * r), (-0.6 * half, 0.6 * half), (0.03, clearance - arm.link_radius_m))
    above = frame.span((at - 0.15 * r, at + 0.15 * r), (-0.6 * half, 0.6 * half),
                       (clearance + bar + 0.1 * r, clearance + bar + 0.35 * r))
    return TableFamilyScene(boxes, (behind,), (above, _far_side(arm, frame.bearing)))


def tall_gap(arm: ArmGeometry, rng: np.random.Generator) -> TableFamilyScene:
    """Two boxes taller than the arm with a gap 1.3-1.8 link diameters wide between them; goals behind the
    gap, starts on the far side."""
    r = arm.reach_m
    frame = _Frame(float(rng.uniform(0.0, 2.0 * math.pi)))
    at = float(rng.uniform(0.35, 0.5)) * r
    depth, width = float(rng.uniform(0.12, 0.2)) * r, float(rng.uniform(0.3, 0.45)) * r
    gap = float(rng.uniform(1.3, 1.8)) * 2 * arm.link_radius_m
    height = arm.shoulder_z_m + 1.1 * r
    boxes = (frame.span((at, at + depth), (0.5 * gap, 0.5 * gap + width), (0.0, height)),
             frame.span((at, at + depth), (-0.5 * gap - width, -0.5 * gap), (0.0, height)))
    behind = frame.span((at + depth + arm.link_radius_m, 0.9 * r), (-0.5 * gap - 0.1 * r, 0.5 * gap + 0.1 * r),
                        (0.05, arm.shoulder_z_m + 0.5 * r))
    return TableFamilyScene(boxes, (behind,), (_far_side(arm, frame.bearing),))
