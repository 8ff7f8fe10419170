"""A robot's planning settings, read from the JSON file shipped beside its URDF."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from service.errors import URDFError
from service.robots.urdf_tree import ChainSelection


@dataclass(frozen=True)
class TableSettings:
    """The table the arm stands on: an axis-aligned box in the base frame (m); its top is usually z = 0."""

    center_m: tuple[float, float, float]
    size_m: tuple[float, float, float]

    @property
    def top_z_m(self) -> float:
        return self.center_m[2] + self.size_m[2] / 2.0


@dataclass(frozen=True)
class SelfCollisionSkip:
    """A pair of links never checked against each other, and why."""

    links: tuple[str, str]
    reason: str


@dataclass(frozen=True)
class RobotSettings:
    """Planning settings that a URDF does not carry.

    ``continuous_joint_range_rad`` is the (lower, upper) range the planner uses for every continuous
    joint. ``workspace_dim`` is 2 for a top-view planar arm (obstacles in the z = 0 plane), else 3.
    Links named in ``table_skip_links`` rest on the table and are not checked against it; links joined
    by a joint (directly or through links without collision geometry) are never checked for
    self-collision, nor are the ``self_collision_skip_pairs``.
    """

    description: str
    workspace_dim: int
    continuous_joint_range_rad: tuple[float, float]
    acceleration_limits_rad_s2: tuple[float, ...]
    home_configuration_rad: tuple[float, ...]
    table: TableSettings | None
    table_skip_links: tuple[str, ...]
    self_collision_skip_pairs: tuple[SelfCollisionSkip, ...]
    velocity_limits_rad_s: tuple[float, ...] | None = None  # None: the URDF's <limit velocity>
    chain: ChainSelection = field(default_factory=ChainSelection)  # the planned chain (None fields: defaults)
    derivation: dict | None = None  # how derived settings were found (sampling counts), kept for the reader


def load_robot_settings(path: Path) -> RobotSettings:
    """Read and validate a robot settings JSON file."""
    try:
        raw = json.loads(Path(path).read_text())
        if not isinstance(raw, dict):
            raise TypeError(f"expected a JSON object at the top level; got {type(raw).__name__}")
        table = raw.get("table")
        settings = RobotSettings(
            description=str(raw.get("description", "")),
            workspace_dim=int(raw["workspace_dim"]),
            continuous_joint_range_rad=tuple(float(v) for v in raw["continuous_joint_range_rad"]),
            acceleration_limits_rad_s2=tuple(float(v) for v in raw["acceleration_limits_rad_s2"]),
            home_configuration_rad=tuple(float(v) for v in raw["home_configuration_rad"]),
            table=None
            if table is None
            else TableSettings(
                center_m=tuple(float(v) for v in table["center_m"]),
                size_m=tuple(float(v) for v in table["size_m"]),
            ),
            table_skip_links=tuple(str(v) for v in raw.get("table_skip_links", [])),
            self_collision_skip_pairs=tuple(
                SelfCollisionSkip(links=(str(p["links"][0]), str(p["links"][1])), reason=str(p["reason"]))
                for p in raw.get("self_collision_skip_pairs", [])
            ),
            velocity_limits_rad_s=None if raw.get("velocity_limits_rad_s") is None
            else tuple(float(v) for v in raw["velocity_limits_rad_s"]),
            chain=_chain_selection(raw.get("chain")),
            derivation=raw.get("derivation"),
        )
    except (OSError, ValueError, KeyError, TypeError, IndexError) as error:
        raise URDFError(f"robot settings file {path} is invalid: {error!r}") from error
    _check_settings(settings, path)
    return settings


def _chain_selection(raw) -> ChainSelection:
    """robot.json's ``"chain": {"base": LINK, "tip": LINK, "locks": {JOINT: VALUE}}`` (any part may be absent)."""
    if raw is None:
        return ChainSelection()
    if not isinstance(raw, dict):
        raise TypeError(f"chain must be an object with base, tip and locks; got {type(raw).__name__}")
    locks = raw.get("locks") or {}
    if not isinstance(locks, dict):
        raise TypeError("chain.locks must be an object {joint: value}")
    return ChainSelection(base=None if raw.get("base") is None else str(raw["base"]),
                          tip=None if raw.get("tip") is None else str(raw["tip"]),
                          locks=tuple(sorted((str(k), float(v)) for k, v in locks.items())))


def _check_settings(settings: RobotSettings, path: Path) -> None:
    if settings.workspace_dim not in (2, 3):
        raise URDFError(f"{path}: workspace_dim must be 2 or 3; got {settings.workspace_dim}")
    limits = settings.continuous_joint_range_rad
    if len(limits) != 2 or not (np.isfinite(limits).all() and limits[0] < limits[1]):
        raise URDFError(f"{path}: continuous_joint_range_rad must be [lower, upper], finite, lower < upper; "
                        f"got {list(limits)}")
    if not all(np.isfinite(a) and a > 0 for a in settings.acceleration_limits_rad_s2):
        raise URDFError(f"{path}: acceleration_limits_rad_s2 must be finite and > 0; "
                        f"got {list(settings.acceleration_limits_rad_s2)}")
    velocities = settings.velocity_limits_rad_s
    if velocities is not None and not all(np.isfinite(v) and v > 0 for v in velocities):
        raise URDFError(f"{path}: velocity_limits_rad_s must be finite and > 0 (or absent: the URDF's); "
                        f"got {list(velocities)}")
    if not np.isfinite(settings.home_configuration_rad).all():
        raise URDFError(f"{path}: home_configuration_rad must be finite numbers")
    table = settings.table
    if table is not None and not (len(table.center_m) == 3 and len(table.size_m) == 3
                                  and np.isfinite(table.center_m).all() and np.all(np.asarray(table.size_m) > 0)):
        raise URDFError(f"{path}: table must have center_m [x, y, z] and size_m [x, y, z] > 0 (metres)")
