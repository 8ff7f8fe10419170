"""Planning settings for a URDF that comes without ``robot.json``, derived from the URDF alone.

- planar (every actuated axis along ±z and every joint origin in the z = 0 plane): ``workspace_dim`` 2, no table;
  otherwise 3, standing on a floor slab whose top is z = 0, 4 × the reach wide;
- continuous joints over [-π, π]; accelerations 2 × each joint's velocity limit (per second); home: 0 clamped
  into the limits;
- links whose geometry reaches below z = 1 cm at home and whose height never changes (only vertical-axis joints
  above them) rest on the floor (not checked against it); every other link is, so nothing passes under the floor;
- self-collision pairs to skip sampled over many configurations (service.robots.self_collision);
- the planned chain (base, tip, locked joints) written out, so that the file says what was planned.
The dataset command writes these into the robot folder's robot.json, where they can be edited.
"""

from __future__ import annotations

import math

import numpy as np

from service.robots.covers import compute_covers, shape_capsules
from service.robots.kinematics import KinematicChain
from service.robots.self_collision import SAMPLES, derive_skip_pairs
from service.robots.settings import RobotSettings, TableSettings
from service.robots.urdf_loader import ParsedURDF
from service.robots.urdf_tree import ChainSelection
from service.robots.world import capsules_in_world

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
    a, b = capsules_in_world(frames[..., :3, :3], frames[..., :3, 3], ends[0], ends[1])
    return a, b, np.array([c[2] for c in caps]), links


def reach_m(parsed: ParsedURDF, samples: int = REACH_SAMPLES, seed: int = 0) -> float:
    """How far (m) from the base origin the arm's geometry reaches, over random configurations (a lower bound
    that is tight for reasonable samples)."""
    dof = len(parsed.actuated_joints)
    limits = _limits(parsed)
    q = np.random.default_rng(seed).uniform(limits[:, 0], limits[:, 1], (samples, dof))
    poses = KinematicChain(parsed.joints, len(parsed.link_names), dof).link_poses(q)
    a, b, radii, _ = _world_capsules(parsed, poses)
    return float((np.maximum(np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)) + radii).max())


def floor_invariant_links(parsed: ParsedURDF) -> set[int]:
    """Links whose height never changes: every actuated joint above them turns about the vertical (z) axis."""
    dof = len(parsed.actuated_joints)
    poses = KinematicChain(parsed.joints, len(parsed.link_names), dof).link_poses(np.zeros((1, dof)))[0]
    invariant = {0}
    for joint in parsed.joints:
        if joint.parent_link_index not in invariant:
            continue
        world_axis = poses[joint.parent_link_index, :3, :3] @ joint.origin[:3, :3] @ joint.axis
        if joint.actuated_index is None or (joint.joint_type != "prismatic" and abs(abs(world_axis[2]) - 1) < 1e-9):
            invariant.add(joint.child_link_index)
    return invariant


def default_settings(parsed: ParsedURDF, covers: tuple | None = None, samples: int = SAMPLES) -> RobotSettings:
    """Settings for ``parsed`` as the module docstring says; ``covers`` are its meshes' sphere covers (None:
    computed), ``samples`` the configurations the self-collision pairs are sampled at."""
    covers = compute_covers(parsed.shapes) if covers is None else covers
    joints = parsed.actuated_joints
    dof = len(joints)
    limits = _limits(parsed)
    home = np.clip(np.zeros(dof), limits[:, 0], limits[:, 1])
    planar = _is_planar(parsed)
    table, table_skip = None, ()
    if not planar:
        width = 4.0 * reach_m(parsed)
        table = TableSettings(center_m=(0.0, 0.0, -FLOOR_THICKNESS_M / 2), size_m=(width, width, FLOOR_THICKNESS_M))
        table_skip = _floor_links(parsed, covers, home)
    skips, derivation = derive_skip_pairs(parsed, covers, limits, samples=samples)
    return RobotSettings(
        description=f"{parsed.robot_name} (settings derived from its URDF)",
        workspace_dim=2 if planar else 3,
        continuous_joint_range_rad=(-math.pi, math.pi),
        acceleration_limits_rad_s2=tuple(ACCELERATION_PER_VELOCITY * j.velocity_limit for j in joints),
        home_configuration_rad=tuple(float(v) for v in home),
        table=table,
        table_skip_links=table_skip,
        self_collision_skip_pairs=skips,
        chain=ChainSelection(base=parsed.base_link, tip=parsed.tip_link, locks=tuple(
            (name, value) for name, value in parsed.locked_joints if name not in parsed.mimic_followers)),
        derivation=derivation,
    )


def _floor_links(parsed: ParsedURDF, covers: tuple, home: np.ndarray) -> tuple[str, ...]:
    """Links resting on the floor: geometry below 1 cm at home on a link whose height never changes (a moving
    link is always checked against the floor, so nothing swings under it)."""
    dof = len(parsed.actuated_joints)
    link, a_local, b_local, radii = shape_capsules(parsed.shapes, covers)
    poses = KinematicChain(parsed.joints, len(parsed.link_names), dof).link_poses(home[None])[0]
    lowest = np.minimum(np.einsum("cij,cj->ci", poses[link, :3, :3], a_local)[:, 2],
                        np.einsum("cij,cj->ci", poses[link, :3, :3], b_local)[:, 2]) + poses[link, 2, 3] - radii
    fixed = floor_invariant_links(parsed)
    return tuple(sorted({parsed.link_names[k] for k in link[lowest < FLOOR_CONTACT_M] if k in fixed}))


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
        **({} if settings.chain == ChainSelection() else {"chain": settings.chain.as_json()}),
        **({} if settings.derivation is None else {"derivation": settings.derivation}),
    }
