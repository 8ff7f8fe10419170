"""One plan call's options: deadline, which stages run, and each stage's own options (ms, rad, m).

Each stage's options live beside the stage (``DescentOptions`` in ``descent.py``, ``RepairOptions`` in
``repair.py``, ``ShortcutOptions`` in ``shortcut.py``, ``TrajectoryOptions`` in ``timing.py``, the validation's
``MotionResolution``) and check their own ranges; ``PlanOptions`` gathers them. The API's ``PlanOptionsSpec``
(``service/app/requests.py``) maps its fields onto these (``PLAN_OPTION_FIELDS`` there), pinned by
tests/service/app/test_plan_options.py.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from service.collision.motion import MotionResolution
from service.planner.descent import DescentOptions
from service.planner.repair import RepairOptions
from service.planner.shortcut import ShortcutOptions
from service.planner.stages import InvalidPlanOptionsError
from service.planner.timing import TrajectoryOptions

MAX_TIMEOUT_MS = 600_000.0
"""Longest deadline of one plan call (ms); the service's C2G_MAX_TIMEOUT_MS may lower it."""
JOIN_MODES = ("velocity", "at_rest")
"""How a streamed trajectory's later chunks join (``service.planner.streaming``): ``velocity`` (replace the previous
chunk's tail from a switch time, the velocity carried across; at rest where that cannot be done, with the reason)
or ``at_rest`` (every later chunk starts where and when the previous one ends, at rest)."""

__all__ = ["JOIN_MODES", "MAX_TIMEOUT_MS", "DescentOptions", "InvalidPlanOptionsError", "PlanOptions", "RepairOptions",
           "ShortcutOptions", "TrajectoryOptions"]


@dataclass(frozen=True)
class PlanOptions:
    """One plan call.

    timeout_ms: deadline for the whole call (encode to time parameterisation), in (0, MAX_TIMEOUT_MS].
    fallback: repair a failed descent with the robot's roadmap (robots that ship one), then OMPL RRT-Connect
        (without it, a failed descent is ``no_path``).
    smooth: shortcut the path (validated again with FCL).
    time_parameterize: also return times, velocities and accelerations within the robot's limits.
    use_model: follow the learned cost-to-go (False: the classical planner alone).
    descent: the descent's stepping.
    validation: FCL resolution for every returned edge (default: no link point moves more than 1 cm).
    repair: the repair's RRT-Connect rounds, roots and finish reserve.
    smoothing: the shortcutting's rounds and seed.
    trajectory: limits scaling and sampling of the time parameterisation.
    joins: one of JOIN_MODES, for streamed trajectories only (``plan_streamed``; ``Planner.plan`` returns one
        trajectory and has no joins).
    """

    timeout_ms: float = 1000.0
    fallback: bool = True
    smooth: bool = True
    time_parameterize: bool = False
    use_model: bool = True
    descent: DescentOptions = field(default_factory=DescentOptions)
    validation: MotionResolution = field(default_factory=lambda: MotionResolution(adaptive=False))
    repair: RepairOptions = field(default_factory=RepairOptions)
    smoothing: ShortcutOptions = field(default_factory=ShortcutOptions)
    trajectory: TrajectoryOptions = field(default_factory=TrajectoryOptions)
    joins: str = "velocity"

    def __post_init__(self) -> None:
        if not 0 < self.timeout_ms <= MAX_TIMEOUT_MS:
            raise InvalidPlanOptionsError(f"timeout_ms must be in (0, {MAX_TIMEOUT_MS:.0f}] ms; got "
                                          f"{self.timeout_ms!r}")
        if not isinstance(self.joins, str) or self.joins not in JOIN_MODES:
            raise InvalidPlanOptionsError(f"joins must be one of {', '.join(JOIN_MODES)}; got {self.joins!r}")
