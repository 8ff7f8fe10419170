"""RobotModel: joints, limits, collision shapes and forward kinematics of one serial-chain arm."""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from service.errors import InvalidConfigurationError, URDFError
from service.robots.covers import compute_covers, load_covers
from service.robots.defaults import default_settings
from service.robots.geometry import LinkShape
from service.robots.kinematics import KinematicChain
from service.robots.settings import RobotSettings, TableSettings, load_robot_settings
from service.robots.urdf_loader import ParsedURDF, load_urdf
from service.robots.urdf_tree import ChainSelection

LIMIT_CLAMP_TOLERANCE_RAD = 1e-6


@dataclass(frozen=True, eq=False)
class RobotModel:
    """Everything the planner needs to know about an arm. Angles in rad, lengths in m.

    ``joint_limits_rad`` (dof, 2) holds (lower, upper) per actuated joint; continuous joints get the
    settings' ``continuous_joint_range_rad`` (±π for the built-in robots). ``self_collision_pairs``
    lists the (link index, link index) pairs checked for self-collision; ``table_link_indices`` the
    links checked against the table. ``link_lever_arms_m`` (dof, L) bounds how far any point of link
    l's collision geometry moves per unit motion of joint j (m/rad; 0 where j does not move l), and
    ``joint_lever_arms_m`` (dof,) is its maximum over links, for motion-check resolution.
    """

    name: str
    urdf_path: Path
    parsed: ParsedURDF
    settings: RobotSettings
    chain: KinematicChain
    joint_limits_rad: np.ndarray
    velocity_limits_rad_s: np.ndarray
    acceleration_limits_rad_s2: np.ndarray
    continuous_joints: np.ndarray
    self_collision_pairs: tuple[tuple[int, int], ...]
    table_link_indices: tuple[int, ...]
    link_lever_arms_m: np.ndarray
    joint_lever_arms_m: np.ndarray
    sphere_covers: tuple = ()  # per shape: a SphereCover (link frame) for meshes, None for primitives

    @property
    def dof(self) -> int:
        return self.chain.dof

    @property
    def urdf_sha256(self) -> str:
        return self.parsed.sha256

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.parsed.actuated_joints)

    @property
    def joint_types(self) -> tuple[str, ...]:
        return tuple(j.joint_type for j in self.parsed.actuated_joints)

    @property
    def link_names(self) -> tuple[str, ...]:
        return self.parsed.link_names

    @property
    def shapes(self) -> tuple[LinkShape, ...]:
        return self.parsed.shapes

    @property
    def workspace_dim(self) -> int:
        return self.settings.workspace_dim

    @property
    def table(self) -> TableSettings | None:
        return self.settings.table

    @property
    def home_configuration_rad(self) -> np.ndarray:
        return np.asarray(self.settings.home_configuration_rad, dtype=float)

    def validate_configurations(self, q, what: str = "configurations") -> np.ndarray:
        """Check q (B, dof) and return a float64 copy clamped into the joint limits.

        Values at most 1e-6 rad outside a limit are clamped; anything else wrong (shape, NaN/inf, beyond
        the limits) raises InvalidConfigurationError naming the joint and the expected range.
        """
        try:
            array = np.array(q, dtype=float)
        except (TypeError, ValueError) as error:
            raise InvalidConfigurationError(f"{what} must be numbers of shape (B, {self.dof}) for robot "
                                            f"{self.name!r}: {error}") from error
        lower, upper, lowest, highest, finite = self._limit_bounds
        # the common case first: within finite tolerant bounds (a comparison with NaN is false, so such a row is
        # finite too), the same values as the checks and the clip below
        if (finite and array.ndim == 2 and array.shape[1] == self.dof
                and ((array >= lowest) & (array <= highest)).all()):
            return np.minimum(np.maximum(array, lower), upper)
        if array.ndim != 2 or array.shape[1] != self.dof:
            raise InvalidConfigurationError(
                f"{what} must have shape (B, {self.dof}) for robot {self.name!r} "
                f"(joints {', '.join(self.joint_names)}); got shape {array.shape}")
        bad_rows = np.flatnonzero(~np.isfinite(array).all(axis=1))
        if bad_rows.size:
            raise InvalidConfigurationError(f"{what} must be finite; {bad_rows.size} row(s) contain NaN or "
                                            f"inf (first: row {bad_rows[0]})")
        outside = (array < lowest) | (array > highest)
        if outside.any():
            row, col = np.argwhere(outside)[0]
            raise InvalidConfigurationError(
                f"{what}: joint {self.joint_names[col]!r} = {array[row, col]:.6g} (row {row}) is outside "
                f"its limits [{lower[col]:.6g}, {upper[col]:.6g}]; expected values within the limits "
                f"(up to {LIMIT_CLAMP_TOLERANCE_RAD:g} rad outside is clamped)")
        return np.clip(array, lower, upper)

    @functools.cached_property
    def _limit_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
        """(lower, upper, lower - tolerance, upper + tolerance, all finite): each (dof,) rad, the limits and how far
        outside them a value is still clamped (LIMIT_CLAMP_TOLERANCE_RAD)."""
        lower, upper = self.joint_limits_rad[:, 0].copy(), self.joint_limits_rad[:, 1].copy()
        finite = bool(np.isfinite(lower).all() and np.isfinite(upper).all())
        return lower, upper, lower - LIMIT_CLAMP_TOLERANCE_RAD, upper + LIMIT_CLAMP_TOLERANCE_RAD, finite

    def validate_configuration(self, q, what: str = "configuration") -> np.ndarray:
        """Check one configuration (dof,) and return it clamped; see validate_configurations."""
        try:
            array = np.array(q, dtype=float)
        except (TypeError, ValueError) as error:
            raise InvalidConfigurationError(f"{what} must be a list of {self.dof} numbers for robot "
                                            f"{self.name!r}: {error}") from error
        if array.ndim != 1 or array.shape[0] != self.dof:
            raise InvalidConfigurationError(
                f"{what} must be a list of {self.dof} joint values for robot {self.name!r} "
                f"(joints {', '.join(self.joint_names)}); got shape {array.shape}")
        return self.validate_configurations(array[None, :], what)[0]

    def forward_kinematics(self, q) -> np.ndarray:
        """Link poses (B, L, 4, 4) in the base frame (m) for configurations q (B, dof), validated."""
        return self.chain.link_poses(self.validate_configurations(q))

    def sample_configurations(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` configurations drawn uniformly within the joint limits -> (count, dof)."""
        lower, upper = self.joint_limits_rad[:, 0], self.joint_limits_rad[:, 1]
        return rng.uniform(lower, upper, size=(count, self.dof))


def build_robot_model(name: str, urdf_path: Path, settings_path: Path | None = None,
                      covers_path: Path | None = None, selection: ChainSelection | None = None,
                      package_paths: Sequence[str | os.PathLike] = ()) -> RobotModel:
    """Load a robot from its URDF and planning-settings JSON (None: settings derived from the URDF, see
    service.robots.defaults, for the chain ``selection``), with the sphere covers of its meshes from
    ``covers_path`` (None or absent: computed now); raise URDFError on anything inconsistent."""
    settings = None if settings_path is None else load_robot_settings(settings_path)
    parsed = load_urdf(urdf_path, settings.chain if settings is not None else selection, package_paths)
    if settings is None:
        settings, settings_path = default_settings(parsed), Path(urdf_path)
    actuated = parsed.actuated_joints
    dof = len(actuated)
    for field in ("acceleration_limits_rad_s2", "home_configuration_rad", "velocity_limits_rad_s"):
        if getattr(settings, field) is not None and len(getattr(settings, field)) != dof:
            raise URDFError(f"{settings_path}: {field} must have {dof} values (one per actuated joint)")
    limits = np.array([settings.continuous_joint_range_rad if j.joint_type == "continuous" else (j.lower, j.upper)
                       for j in actuated], dtype=float)
    home = np.asarray(settings.home_configuration_rad)
    outside = (home < limits[:, 0] - LIMIT_CLAMP_TOLERANCE_RAD) | (home > limits[:, 1] + LIMIT_CLAMP_TOLERANCE_RAD)
    if outside.any():
        k = int(np.flatnonzero(outside)[0])
        raise URDFError(f"{settings_path}: home_configuration_rad[{k}] = {home[k]} is outside the limits "
                        f"[{limits[k, 0]}, {limits[k, 1]}] of joint {actuated[k].name!r}")
    link_index = {link: i for i, link in enumerate(parsed.link_names)}
    for link in settings.table_skip_links + tuple(n for s in settings.self_collision_skip_pairs for n in s.links):
        if link not in link_index:
            raise URDFError(f"{settings_path}: unknown link {link!r}; expected one of {', '.join(parsed.link_names)}")
    shape_links = sorted({s.link_index for s in parsed.shapes})
    skip_names = [skip.links for skip in settings.self_collision_skip_pairs]
    skipped = {frozenset((link_index[a], link_index[b])) for a, b in skip_names}
    pairs = tuple((a, b) for k, a in enumerate(shape_links) for b in shape_links[k + 2:]
                  if frozenset((a, b)) not in skipped)
    table_links = () if settings.table is None else tuple(
        i for i in shape_links if parsed.link_names[i] not in settings.table_skip_links)
    return RobotModel(
        name=name, urdf_path=Path(urdf_path), parsed=parsed, settings=settings,
        chain=KinematicChain(parsed.joints, len(parsed.link_names), dof),
        joint_limits_rad=limits,
        velocity_limits_rad_s=np.array(settings.velocity_limits_rad_s or [j.velocity_limit for j in actuated],
                                       dtype=float),
        acceleration_limits_rad_s2=np.asarray(settings.acceleration_limits_rad_s2, dtype=float),
        continuous_joints=np.array([j.joint_type == "continuous" for j in actuated]),
        self_collision_pairs=pairs, table_link_indices=table_links,
        link_lever_arms_m=(levers := _lever_arms(parsed)), joint_lever_arms_m=levers.max(axis=1),
        sphere_covers=load_covers(covers_path, parsed.shapes) if covers_path is not None and Path(covers_path).is_file()
        else compute_covers(parsed.shapes),
    )


def _lever_arms(parsed: ParsedURDF) -> np.ndarray:
    """Per actuated joint and link, an upper bound (m/rad; m/m for prismatic) on how far any point of the
    link's collision geometry moves per unit motion of the joint -> (dof, L); 0 where the joint does not
    move the link."""
    levers = np.zeros((len(parsed.actuated_joints), len(parsed.link_names)))
    for row, joint in enumerate(parsed.actuated_joints):
        # reach[k]: bound on the distance from the joint's frame origin to link k's frame origin
        reach = {joint.child_link_index: 0.0}
        for later in parsed.joints:
            if later.parent_link_index in reach:
                travel = max(abs(later.lower), abs(later.upper)) if later.joint_type == "prismatic" else 0.0
                reach[later.child_link_index] = (reach[later.parent_link_index]
                                                 + float(np.linalg.norm(later.origin[:3, 3])) + travel)
        for shape in parsed.shapes:
            if shape.link_index in reach:
                a, b, radius = shape.bounding_capsule()
                bound = 1.0 if joint.joint_type == "prismatic" else (
                    reach[shape.link_index] + max(np.linalg.norm(a), np.linalg.norm(b)) + radius)
                levers[row, shape.link_index] = max(levers[row, shape.link_index], bound)
    return levers
