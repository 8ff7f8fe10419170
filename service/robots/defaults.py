"""Planning settings for a URDF that comes without ``robot.json``, derived from the URDF alone.

- planar (every actuated axis along ±z and every joint origin in the z = 0 plane): ``workspace_dim`` 2, no table;
  otherwise 3, standing on a floor slab whose top is z = 0, 4 × the reach wide;
- continuous joints over [-π, π]; accelerations 2 × each joint's velocity limit (per second); home: 0 clamped
  into the limits;
- links whose geometry reaches below z = 1 cm at home rest on the floor (not checked against it), and
  non-adjacent links whose geometry touches at home are not checked against each other (as MoveIt's setup
  assistant disables pairs always in contact).
The dataset command writes these into the robot folder's robot.json, where they can be edited.
"""

from __future__ import annotations

import math

import numpy as np

from service.robots.kinematics import KinematicChain
from service.robots.settings import RobotSettings, SelfCollisionSkip, TableSettings
from service.robots.urdf_loader import ParsedURDF

FLOOR_THICKNESS_M = 0.05
FLOOR_CONTACT_M = 0.01
ACCELERATION_PER_VELOCITY = 2.0  # rad/s² per rad/s
REACH_SAMPLES = 512


def _is_planar(parsed: ParsedURDF) -> bool:
    for joint in parsed.joints:
        if abs(joint.origin[2, 3]) > 1e-9 or not np.allclose(joint.origin[:3, 2], (0, 0, 1), atol=1e-9):
            return False
        if joint.actuated_index is not None and abs(abs(joint.axis[2]) - 1.0) > 1e-9:
            return False
    return True


def _limits(parsed: ParsedURDF) -> np.ndarray:
    return np.array([(-math.pi, math.pi) if j.joint_type == "continuous" else (j.lower, j.upper)
                     for j in parsed.actuated_joints], dtype=float)


def _world_capsules(parsed: ParsedURDF, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per shape at link poses (B, L, 4, 4): segment ends (B, S, 3) twice, radii (S,), link index (S,)."""
    caps = [s.bounding_capsule() for s in parsed.shapes]
    links = np.array([s.link_index for s in parsed.shapes])
    ends = [np.array([c[k] for c in caps]) for k in (0, 1)]
    frames = poses[:, links]
    world = [np.einsum("bsij,sj->bsi", frames[..., :3, :3], e) + frames[..., :3, 3] for e in ends]
    return world[0], world[1], np.array([c[2] for c in caps]), links


def reach_m(parsed: ParsedURDF, samples: int = REACH_SAMPLES, seed: int = 0) -> float:
    """How far (m) from the base origin the arm's geometry reaches, over random configurations (a lower bound
    that is tight for reasonable samples)."""
    dof = len(parsed.actuated_joints)
    limits = _limits(parsed)
    q = np.random.default_rng(seed).uniform(limits[:, 0], limits[:, 1], (samples, dof))
    poses = KinematicChain(parsed.joints, len(parsed.link_names), dof).link_poses(q)
    a, b, radii, _ = _world_capsules(parsed, poses)
    return float((np.maximum(np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)) + radii).max())


def default_settings(parsed: ParsedURDF) -> RobotSettings:
    """Settings for ``parsed`` as the module docstring says."""
    from service.collision.segments import segment_distances  # the collision package imports robots

    joints = parsed.actuated_joints
    dof = len(joints)
    limits = _limits(parsed)
    home = np.clip(np.zeros(dof), limits[:, 0], limits[:, 1])
    planar = _is_planar(parsed)
    poses = KinematicChain(parsed.joints, len(parsed.link_names), dof).link_poses(home[None])
    a, b, radii, links = (x[0] if x.ndim > 1 else x for x in _world_capsules(parsed, poses))
    table, table_skip = None, ()
    if not planar:
        width = 4.0 * reach_m(parsed)
        table = TableSettings(center_m=(0.0, 0.0, -FLOOR_THICKNESS_M / 2), size_m=(width, width, FLOOR_THICKNESS_M))
        low = np.minimum(a[:, 2], b[:, 2]) - radii < FLOOR_CONTACT_M
        table_skip = tuple(sorted({parsed.link_names[i] for i in links[low]}))
    shape_links = sorted(set(links.tolist()))
    skips = []
    for k, first in enumerate(shape_links):
        for second in shape_links[k + 2:]:
            i, j = np.flatnonzero(links == first), np.flatnonzero(links == second)
            gap = segment_distances(a[i][:, None], b[i][:, None], a[j][None], b[j][None]) - radii[i][:, None] - radii[j]
            if (gap <= 0).any():
                skips.append(SelfCollisionSkip((parsed.link_names[first], parsed.link_names[second]),
                                               "in contact at the home configuration (derived default)"))
    return RobotSettings(
        description=f"{parsed.robot_name} (settings derived from its URDF)",
        workspace_dim=2 if planar else 3,
        continuous_joint_range_rad=(-math.pi, math.pi),
        acceleration_limits_rad_s2=tuple(ACCELERATION_PER_VELOCITY * j.velocity_limit for j in joints),
        home_configuration_rad=tuple(float(v) for v in home),
        table=table,
        table_skip_links=table_skip,
        self_collision_skip_pairs=tuple(skips),
    )


def settings_json(settings: RobotSettings) -> dict:
    """``settings`` as robot.json holds it (see service.robots.settings.load_robot_settings)."""
    return {
        "description": settings.description,
        "workspace_dim": settings.workspace_dim,
        "continuous_joint_range_rad": list(settings.continuous_joint_range_rad),
        "acceleration_limits_rad_s2": list(settings.acceleration_limits_rad_s2),
        "home_configuration_rad": list(settings.home_configuration_rad),
        "table": None if settings.table is None else {"center_m": list(settings.table.center_m),
                                                      "size_m": list(settings.table.size_m)},
        "table_skip_links": list(settings.table_skip_links),
        "self_collision_skip_pairs": [{"links": list(s.links), "reason": s.reason}
                                      for s in settings.self_collision_skip_pairs],
        **({} if settings.velocity_limits_rad_s is None
           else {"velocity_limits_rad_s": list(settings.velocity_limits_rad_s)}),
    }
