"""Planning options: deadline, stages to run and the descent's step, all in ms, rad and m."""

from __future__ import annotations

from dataclasses import dataclass, field

from service.collision.motion import MotionResolution
from service.errors import C2GError
from service.planner.timing import TrajectoryOptions


class InvalidPlanOptionsError(C2GError):
    """Planning options outside their allowed ranges."""


@dataclass(frozen=True)
class DescentOptions:
    """The learned descent (and the greedy control, which uses the same stepping).

    step_rad: joint-space length (Euclidean norm, rad) of one descent step.
    candidates: directions tried when the gradient step collides or makes no progress (the gradient's
        neighbourhood plus each joint's ± axis); the free one with the lowest predicted cost wins.
    revisit_penalty: cost (as a fraction of step_rad) added per earlier waypoint within step_rad of a
        candidate; pushes the descent out of loops.
    stall_steps: stop when the best predicted cost has not fallen for this many steps.
    connect_radius_rad: within this joint-space distance of the goal, try the straight motion to it.
    max_steps: upper bound on descent steps (None: 4 x the straight-line distance / step_rad + 50).
    """

    step_rad: float = 0.1
    candidates: int = 24
    revisit_penalty: float = 0.5
    stall_steps: int = 25
    connect_radius_rad: float = 1.0
    max_steps: int | None = None
    seed: int = 0


@dataclass(frozen=True)
class PlanOptions:
    """One plan call.

    timeout_ms: deadline for the whole call (encode to time parameterisation).
    fallback: repair a failed descent with the robot's roadmap (robots that ship one), then OMPL RRT-Connect
        (without it, a failed descent is ``no_path``).
    smooth: shortcut the path (validated again with FCL).
    time_parameterize: also return times, velocities and accelerations within the robot's limits.
    validation: FCL resolution for every returned edge (default: no link point moves more than 1 cm).
    use_model: follow the learned cost-to-go (False: the classical planner alone).
    trajectory: limits scaling and sampling of the time parameterisation.
    """

    timeout_ms: float = 1000.0
    fallback: bool = True
    smooth: bool = True
    time_parameterize: bool = False
    use_model: bool = True
    descent: DescentOptions = field(default_factory=DescentOptions)
    validation: MotionResolution = field(default_factory=lambda: MotionResolution(adaptive=False))
    smoothing_rounds: int = 8  # batches of 8 random shortcuts after the greedy pass
    trajectory: TrajectoryOptions = field(default_factory=TrajectoryOptions)

    def __post_init__(self) -> None:
        if not 0 < self.timeout_ms <= 600_000:
            raise InvalidPlanOptionsError(f"timeout_ms must be in (0, 600000] ms; got {self.timeout_ms!r}")
        d = self.descent
        if not 0 < d.step_rad <= 1.0:
            raise InvalidPlanOptionsError(f"descent step_rad must be in (0, 1] rad; got {d.step_rad!r}")
        if d.candidates < 1 or d.stall_steps < 1:
            raise InvalidPlanOptionsError(f"descent candidates and stall_steps must be >= 1; got {d.candidates}, "
                                          f"{d.stall_steps}")
        if d.max_steps is not None and d.max_steps < 1:
            raise InvalidPlanOptionsError(f"descent max_steps must be >= 1 or None; got {d.max_steps}")
        if d.revisit_penalty < 0 or d.connect_radius_rad < 0:
            raise InvalidPlanOptionsError("descent revisit_penalty and connect_radius_rad must be >= 0")
        if self.smoothing_rounds < 0:
            raise InvalidPlanOptionsError(f"smoothing_rounds must be >= 0; got {self.smoothing_rounds}")
