"""The shape every planner stage shares: its name (``Stage``), its time (``StageTimings``, ms) and its options error.

A stage is a module of ``service/planner`` with a frozen options dataclass and a typed result; ``Planner`` times it
into ``StageTimings`` under its ``Stage`` name, and a plan that ends without a path names the stage it ended in
(``PlanResult.failed_stage``). The API answer's ``timing_ms`` and ``failed_stage`` are these, key for key.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields
from enum import StrEnum

from service.errors import C2GError


class InvalidPlanOptionsError(C2GError):
    """Planning options outside their allowed ranges."""


class Stage(StrEnum):
    """Where a plan spends its time and where it can end without a path; the values are ``StageTimings`` keys
    (``screen`` has no time of its own: it counts in ``total``)."""

    QUEUE = "queue"  # the API: waiting for a planning slot
    WORKSPACE = "workspace"  # the API: workspace lookup, or building and encoding inline obstacles
    COPY_WAIT = "copy_wait"  # the API: waiting for a free collision-checker copy of the workspace
    IK = "ik"  # a pose goal solved to a goal set
    ENCODE = "encode"  # the one-shot ``plan``: the encoder's generated weights
    SCENE = "scene"  # the one-shot ``plan``: building the scene (checkers, encoding, roadmap)
    SCREEN = "screen"  # FCL check of the start and of each goal before it is tried
    DESCENT = "descent"
    VALIDATE = "validate"
    REPAIR = "repair"
    SMOOTH = "smooth"
    TIME_PARAMETERIZE = "time_parameterize"
    FIRST_CHUNK = "first_chunk"  # a streamed plan: when its first trajectory chunk went out (ms from its start)


PLANNER_STAGES = (Stage.DESCENT, Stage.VALIDATE, Stage.REPAIR, Stage.SMOOTH, Stage.TIME_PARAMETERIZE)
"""The stages ``Planner.plan`` always reports (0 when they did not run)."""


@dataclass
class StageTimings:
    """Milliseconds per stage; None: the stage is not part of this call (left out of ``as_dict`` and the API's
    ``timing_ms``). ``total``: the whole call (the API's: from the request's arrival)."""

    queue: float | None = None
    workspace: float | None = None
    copy_wait: float | None = None
    ik: float | None = None
    encode: float | None = None
    scene: float | None = None
    descent: float | None = None
    validate: float | None = None
    repair: float | None = None
    smooth: float | None = None
    time_parameterize: float | None = None
    first_chunk: float | None = None
    total: float | None = None

    @classmethod
    def planner(cls) -> StageTimings:
        """The planner's timings before it runs: every stage of PLANNER_STAGES at 0 ms."""
        return cls(**dict.fromkeys(PLANNER_STAGES, 0.0))

    def add(self, stage: Stage, ms: float) -> None:
        """Add ``ms`` to ``stage``'s time (from 0 when it had none)."""
        setattr(self, stage, (getattr(self, stage) or 0.0) + ms)

    @contextmanager
    def timed(self, stage: Stage) -> Iterator[None]:
        """Add the time the block takes (also when it raises) to ``stage``."""
        began = time.perf_counter()
        try:
            yield
        finally:
            self.add(stage, (time.perf_counter() - began) * 1e3)

    def rounded(self, digits: int = 4) -> StageTimings:
        """A copy with every time rounded to ``digits`` decimals."""
        return StageTimings(**{k: None if v is None else round(v, digits) for k, v in self._values().items()})

    def merged(self, other: StageTimings) -> StageTimings:
        """Stage by stage sums of two parts of one call (None where neither has the stage); ``total`` is summed too."""
        mine, theirs = self._values(), other._values()
        return StageTimings(**{k: None if mine[k] is None and theirs[k] is None
                               else (mine[k] or 0.0) + (theirs[k] or 0.0) for k in mine})

    def as_dict(self) -> dict[str, float]:
        """The stages present (not None), in field order: the API's ``timing_ms``."""
        return {k: v for k, v in self._values().items() if v is not None}

    def _values(self) -> dict[str, float | None]:
        """Every field by name, in field order (``dataclasses.asdict`` without its deep copies: all are floats)."""
        return {name: getattr(self, name) for name in _FIELD_NAMES}


_FIELD_NAMES = tuple(f.name for f in fields(StageTimings))
