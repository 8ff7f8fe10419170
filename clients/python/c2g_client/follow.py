"""Following a ``/plan/stream`` trajectory as a robot controller would (``c2g-client follow``).

``follow`` sends a ``"stream": "trajectory"`` plan request and starts moving when the first ``trajectory`` message
arrives: at a fixed control rate it commands the position interpolated (cubic Hermite on positions and
velocities) at the motion time, while later messages keep arriving. A chunk with ``replaces_from_s`` (a velocity
join) replaces the points after that time, as a ROS controller replaces the trajectory it follows from a new
trajectory's first point: its first point is the old trajectory's point there (position and velocity), so the
commands go on without a stop; the report records each switch (``switches``: the switch time, how late it came,
and the largest joint velocity jump |Δv| between the old and new trajectory where the controller switched). When
the motion time passes the last point received and the plan is not finished, the controller holds that point (every
chunk ends at rest, so holding is safe) and its motion clock waits; the report says how long and where (an
``"at_rest"`` join that came in time costs no wait, but the motion stops there). ``speedup`` runs the motion clock
faster than the wall clock (tests, demos); the server places switch times by the wall clock, so at a speedup a
switch may come late: the controller then switches where it is (``late_s`` > 0, a small jump).
"""

from __future__ import annotations

import asyncio
import bisect
import json
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import websockets

from c2g_client.errors import C2GAPIError

_WAIT_EPS_S = 1e-9


class TrajectoryBuffer:
    """Points received so far: times (s from the motion's start), positions (rad) and velocities (rad/s)."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.positions: list[list[float]] = []
        self.velocities: list[list[float]] = []
        self.motion_t = 0.0  # the controller's motion clock (s), kept by its control loop

    def replace_from(self, t: float, points: Sequence[dict[str, Any]]) -> tuple[float, float]:
        """Drop the points at or after ``t`` (s) and go on with ``points`` (the first at ``t``); (how late, s, the
        switch came for the motion clock, and the largest joint velocity jump, rad/s, where the controller
        switches: at ``t``, or where the motion clock already is when late)."""
        at = max(t, self.motion_t)
        before = self.velocity(at) if self.times else None
        keep = bisect.bisect_left(self.times, t)
        del self.times[keep:], self.positions[keep:], self.velocities[keep:]
        self.extend(points)
        after = self.velocity(at)
        jump = 0.0 if before is None else max(abs(a - b) for a, b in zip(before, after, strict=True))
        return max(0.0, self.motion_t - t), jump

    def extend(self, points: Sequence[dict[str, Any]]) -> None:
        for point in points:
            if self.times and point["time_from_start_s"] <= self.times[-1]:
                raise C2GAPIError(502, f"trajectory times must increase; got {point['time_from_start_s']} after "
                                  f"{self.times[-1]}")
            self.times.append(point["time_from_start_s"])
            self.positions.append(point["positions"])
            self.velocities.append(point["velocities"])

    @property
    def end_s(self) -> float:
        return self.times[-1] if self.times else 0.0

    def velocity(self, t: float) -> list[float]:
        """The velocity (rad/s) at motion time ``t``: the derivative of ``sample``'s Hermite cubic (the points'
        velocities at the points, 0 outside them)."""
        if t < self.times[0] or t > self.times[-1]:
            return [0.0] * len(self.positions[0])
        k = min(bisect.bisect_right(self.times, t) - 1, len(self.times) - 2)
        if k < 0:
            return list(self.velocities[0])
        t0, t1 = self.times[k], self.times[k + 1]
        h = t1 - t0
        s = (t - t0) / h
        d00, d10, d01, d11 = (6 * s**2 - 6 * s) / h, 3 * s**2 - 4 * s + 1, (-6 * s**2 + 6 * s) / h, 3 * s**2 - 2 * s
        p0, p1, v0, v1 = self.positions[k], self.positions[k + 1], self.velocities[k], self.velocities[k + 1]
        return [d00 * a + d10 * da + d01 * b + d11 * db for a, b, da, db in zip(p0, p1, v0, v1, strict=True)]

    def sample(self, t: float) -> list[float]:
        """The position (rad) at motion time ``t`` (clamped to the points received): cubic Hermite between the two
        points around it."""
        if t <= self.times[0]:
            return list(self.positions[0])
        if t >= self.times[-1]:
            return list(self.positions[-1])
        k = bisect.bisect_right(self.times, t) - 1
        t0, t1 = self.times[k], self.times[k + 1]
        h = t1 - t0
        s = (t - t0) / h
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        p0, p1, v0, v1 = self.positions[k], self.positions[k + 1], self.velocities[k], self.velocities[k + 1]
        return [h00 * a + h10 * h * da + h01 * b + h11 * h * db for a, b, da, db in zip(p0, p1, v0, v1, strict=True)]


@dataclass
class FollowReport:
    """What a follower saw: ``waits`` as (motion time s, waited s) where it held for lack of points; ``switches``
    as (switch time s, late s, |Δv| rad/s) per velocity join; the commands it sent at ``rate_hz`` (``commands``:
    count; ``final_command`` rad)."""

    status: str = "none"
    reached_goal: bool = False
    message: str = ""
    joint_names: list[str] = field(default_factory=list)
    first_chunk_ms: float | None = None  # wall time from sending the request to the first trajectory message
    result_ms: float | None = None  # ... to the result message
    chunks: int = 0
    messages: int = 0
    motion_duration_s: float = 0.0
    rate_hz: float = 0.0
    speedup: float = 1.0
    commands: int = 0
    waits: list[tuple[float, float]] = field(default_factory=list)
    final_command: list[float] = field(default_factory=list)
    stopped_at: list[float] = field(default_factory=list)
    max_command_step_rad: float = 0.0  # largest change of any joint between consecutive commands
    velocity_joins: int = 0  # chunks that replaced the tail of the one before (velocity carried)
    rest_joins: int = 0  # chunks that went on at rest from the end of the one before (the motion stops there)
    switches: list[tuple[float, float, float]] = field(default_factory=list)
    fallbacks: list[str] = field(default_factory=list)  # why each at-rest join could not carry the velocity

    @property
    def max_switch_jump_rad_s(self) -> float:
        """The largest joint velocity jump at any switch (rad/s): 0 where every switch came in time."""
        return max((jump for _, _, jump in self.switches), default=0.0)

    @property
    def waited_s(self) -> float:
        return sum(w for _, w in self.waits)

    def to_json(self) -> dict[str, Any]:
        return {**self.__dict__, "waited_s": self.waited_s, "max_switch_jump_rad_s": self.max_switch_jump_rad_s}


def trajectory_request(robot: str, workspace: dict[str, Any], start: Sequence[float],
                       goal: Sequence[float] | None = None, goals: Sequence[Sequence[float]] | None = None,
                       goal_pose: dict[str, Any] | None = None, **options: Any) -> dict[str, Any]:
    """The body of a ``"stream": "trajectory"`` request; ``options`` as for /plan (timeout_ms, velocity_scaling,
    acceleration_scaling, sample_interval_s, ...), None values left out."""
    body: dict[str, Any] = {"robot": robot, "workspace": workspace, "start": [float(v) for v in start],
                            "stream": "trajectory",
                            "options": {k: v for k, v in options.items() if v is not None}}
    if goal is not None:
        body["goal"] = [float(v) for v in goal]
    if goals is not None:
        body["goals"] = [[float(v) for v in g] for g in goals]
    if goal_pose is not None:
        body["goal_pose"] = goal_pose
    return body


async def follow(ws_url: str, body: dict[str, Any], rate_hz: float = 100.0, speedup: float = 1.0,
                 headers: dict[str, str] | None = None, timeout_s: float = 60.0) -> FollowReport:
    """Send ``body`` over ``ws_url`` (…/plan/stream) and follow its trajectory (see the module docstring)."""
    if rate_hz <= 0 or speedup <= 0:
        raise ValueError(f"rate_hz and speedup must be > 0; got {rate_hz}, {speedup}")
    report = FollowReport(rate_hz=rate_hz, speedup=speedup)
    buffer = TrajectoryBuffer()
    request_id = body.get("request_id") or uuid.uuid4().hex[:12]
    first_point = asyncio.Event()
    finished = asyncio.Event()
    async with websockets.connect(ws_url, additional_headers=headers or {}, max_size=None) as connection:
        sent = time.perf_counter()
        await connection.send(json.dumps({**body, "request_id": request_id, "stream": "trajectory"}))

        async def receive() -> None:
            async for text in connection:
                message = json.loads(text)
                if message.get("request_id") != request_id:
                    continue
                kind = message["type"]
                if kind == "trajectory":
                    report.messages += 1
                    report.chunks = max(report.chunks, message["chunk"] + 1)
                    report.joint_names = message["joint_names"]
                    replaces = message.get("replaces_from_s")
                    if replaces is not None and message["part"] == 0:
                        late, jump = buffer.replace_from(replaces, message["points"])
                        report.switches.append((replaces, late, jump))
                        report.velocity_joins += 1
                    else:
                        if message.get("join") == "at_rest" and message["part"] == 0:
                            report.rest_joins += 1
                            if message.get("fallback"):
                                report.fallbacks.append(message["fallback"])
                        buffer.extend(message["points"])
                    if report.first_chunk_ms is None:
                        report.first_chunk_ms = (time.perf_counter() - sent) * 1e3
                    first_point.set()
                elif kind == "result":
                    report.result_ms = (time.perf_counter() - sent) * 1e3
                    report.status, report.reached_goal = message["status"], bool(message.get("reached_goal"))
                    report.message, report.stopped_at = message.get("message", ""), message.get("stopped_at") or []
                    report.motion_duration_s = message.get("motion_duration_s", buffer.end_s)
                    finished.set()
                    return
                elif kind == "error":
                    raise C2GAPIError(message["status_code"], message["detail"])
                elif kind == "cancelled":
                    raise C2GAPIError(499, f"request {request_id!r} was cancelled")

        receiver = asyncio.create_task(receive())
        try:
            await asyncio.wait_for(asyncio.wait([receiver, asyncio.create_task(first_point.wait())],
                                                return_when=asyncio.FIRST_COMPLETED), timeout_s)
            if receiver.done():
                receiver.result()  # an error message raises here
            if first_point.is_set():
                await _control_loop(buffer, finished, report, rate_hz, speedup)
            await asyncio.wait_for(receiver, timeout_s)
        finally:
            receiver.cancel()
    return report


async def _control_loop(buffer: TrajectoryBuffer, finished: asyncio.Event, report: FollowReport, rate_hz: float,
                        speedup: float) -> None:
    """Command the interpolated position every 1 / rate_hz s until the motion's end once the plan is finished."""
    period = 1.0 / rate_hz
    motion_t, wall_next = 0.0, time.perf_counter()
    waiting_since: float | None = None
    previous: list[float] | None = None
    while True:
        if motion_t > buffer.end_s + _WAIT_EPS_S:
            if finished.is_set():
                motion_t = buffer.end_s
            elif waiting_since is None:
                waiting_since = buffer.end_s
                waited_from = time.perf_counter()
        if waiting_since is not None and (buffer.end_s > waiting_since or finished.is_set()):
            report.waits.append((waiting_since, time.perf_counter() - waited_from))
            motion_t, waiting_since = waiting_since, None
        buffer.motion_t = motion_t
        command = buffer.sample(min(motion_t, buffer.end_s))
        if previous is not None:
            report.max_command_step_rad = max(report.max_command_step_rad,
                                              max(abs(a - b) for a, b in zip(command, previous, strict=True)))
        previous = command
        report.commands += 1
        if finished.is_set() and motion_t >= buffer.end_s:
            report.final_command = command
            return
        if waiting_since is None:
            motion_t += period * speedup
        wall_next += period
        await asyncio.sleep(max(wall_next - time.perf_counter(), 0.0))
