"""``trajectory`` messages of ``/plan/stream``: one time-parameterised chunk as ROS JointTrajectory-shaped parts.

Each message holds ``joint_names`` and ``points`` (``positions`` rad, ``velocities`` rad/s, ``accelerations``
rad/s², ``time_from_start_s`` from the motion's start), like ``trajectory_msgs/JointTrajectory``; a chunk longer
than fits below MAX_MESSAGE_BYTES is split into ``parts``. Times increase strictly within a chunk. ``join`` says how
a chunk starts: ``"start"`` (the first), ``"velocity"`` (it replaces the previous chunk's points after
``replaces_from_s``, as a ROS controller replaces a trajectory from its first point's time: its first point is the
previous trajectory's point at that time, the same position and velocity) or ``"at_rest"`` (it goes on after the
previous chunk's end, at rest, and leaves out its first point, which is that end; ``fallback`` says why it could not
carry the velocity).
"""

from __future__ import annotations

from typing import Any

from service.planner.streaming import TrajectoryChunk

MAX_MESSAGE_BYTES = 1 << 20
"""Every trajectory message is smaller than this (1 MiB, websockets' default ``max_size``)."""
_BUDGET_BYTES = MAX_MESSAGE_BYTES // 2  # what the points of one message may take, by a generous estimate
_BYTES_PER_VALUE = 26  # a float in JSON ("-0.12345678901234567, ") at most


def points_per_message(dof: int) -> int:
    """How many points of a ``dof``-joint trajectory one message carries (3 dof values and a time each)."""
    return max(1, _BUDGET_BYTES // ((3 * dof + 1) * _BYTES_PER_VALUE + 80))


def chunk_messages(chunk: TrajectoryChunk, joint_names: tuple[str, ...], request_id: str) -> list[dict[str, Any]]:
    """The ``trajectory`` messages (without ``seq``) of ``chunk``, in order."""
    t = chunk.trajectory
    first = 1 if chunk.index > 0 and chunk.replaces_from_s is None else 0
    points = [{"positions": p, "velocities": v, "accelerations": a, "time_from_start_s": s}
              for p, v, a, s in zip(t.positions_rad[first:].tolist(), t.velocities_rad_s[first:].tolist(),
                                    t.accelerations_rad_s2[first:].tolist(), t.times_s[first:].tolist(), strict=True)]
    size = points_per_message(len(joint_names))
    parts = [points[i:i + size] for i in range(0, len(points), size)] or [[]]
    return [{"type": "trajectory", "request_id": request_id, "chunk": chunk.index, "part": k, "parts": len(parts),
             "ends_at_goal": chunk.ends_at_goal, "method": t.method, "joint_names": list(joint_names),
             "start_time_s": float(t.times_s[0]), "end_time_s": float(t.times_s[-1]), "join": chunk.join,
             "replaces_from_s": chunk.replaces_from_s, "fallback": chunk.fallback, "points": part}
            for k, part in enumerate(parts)]
