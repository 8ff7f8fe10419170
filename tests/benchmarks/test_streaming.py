"""c2g-bench stream's controller account: waits at at-rest joins on plan_streamed's motion clock, none at velocity
joins."""

import numpy as np

from benchmarks.streaming import _rests_mid_motion, _waited_s, summarise
from service.planner.result import Trajectory
from service.planner.streaming import Join, TrajectoryChunk


def chunk(index: int, start_s: float, end_s: float, sent_ms: float, join: str) -> TrajectoryChunk:
    times = np.array([start_s, end_s])
    q = np.zeros((2, 1))
    return TrajectoryChunk(index, Trajectory(times, q, q, q, "stop-at-waypoints"), q, False, sent_ms, join,
                           start_s if join == Join.VELOCITY else None)


def test_a_chunk_sent_after_the_motion_before_it_ended_is_waited_for():
    # the first chunk (sent at 10 ms) ends at 0.5 s of motion; the next, at rest, goes out 0.8 s later: 0.3 s wait;
    # the third, at rest, goes out at 1.2 s of wall time, 0.9 s of motion (after the wait), before 1.0 s: no wait
    chunks = [chunk(0, 0.0, 0.5, 10.0, Join.START), chunk(1, 0.5, 1.0, 810.0, Join.AT_REST),
              chunk(2, 1.0, 1.5, 1210.0, Join.AT_REST)]
    assert abs(_waited_s(chunks) - 0.3) < 1e-9


def test_velocity_joins_are_never_waited_for():
    chunks = [chunk(0, 0.0, 0.5, 10.0, Join.START), chunk(1, 0.3, 1.2, 200.0, Join.VELOCITY)]
    assert _waited_s(chunks) == 0.0


def moving(index: int, times, speeds, join: str, replaces_from_s=None) -> TrajectoryChunk:
    times = np.asarray(times, dtype=float)
    v = np.asarray(speeds, dtype=float)[:, None]
    q = np.cumsum(v, axis=0)
    return TrajectoryChunk(index, Trajectory(times, q, v, np.zeros_like(v), "t"), q, False, 0.0, join, replaces_from_s)


def test_rests_mid_motion_count_joins_at_rest_and_corners_no_later_chunk_replaced():
    first = moving(0, [0.0, 0.2, 0.4, 0.6, 0.8], [0.0, 1.0, 0.0, 1.0, 0.0], Join.START)  # a corner at 0.4 s
    assert _rests_mid_motion([first]) == 1
    replaced = moving(1, [0.2, 0.5, 1.0], [1.0, 1.0, 0.0], Join.VELOCITY, 0.2)  # replaces from before the corner
    assert _rests_mid_motion([first, replaced]) == 0
    late = moving(1, [0.6, 0.9, 1.2], [1.0, 1.0, 0.0], Join.VELOCITY, 0.6)  # after it: the corner was executed
    assert _rests_mid_motion([first, late]) == 1
    at_rest = moving(1, [0.8, 1.0, 1.2], [0.0, 1.0, 0.0], Join.AT_REST)
    assert _rests_mid_motion([first, replaced, at_rest]) == 1 and _rests_mid_motion([]) == 0


def test_the_summary_gives_the_whole_plans_time_parameterisation_where_it_ran():
    def record(tp_ms):
        return {"status": "success", "reached_goal": True, "first_chunk_ms": 5.0, "total_ms": 20.0, "share": 0.25,
                "chunks": 1, "motion_s": 1.0, "planner": "c2g", "whole_status": "success", "whole_ms": 12.0,
                "whole_motion_s": 1.0, "whole_time_parameterize_ms": tp_ms, "velocity_joins": 0, "rest_joins": 0,
                "waited_s": 0.0, "rests_mid_motion": 0, "fallbacks": []}

    summary = summarise([record(6.0), record(8.0), record(None)])  # None: the plan failed before timing
    assert summary["whole_time_parameterize_ms"]["n"] == 2
    assert summary["whole_time_parameterize_ms"]["p50"] == 7.0
    assert summarise([record(None)])["whole_time_parameterize_ms"] is None
