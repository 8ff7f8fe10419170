"""Trajectory chunks as messages: split below 1 MiB even at the longest floats, nothing lost or repeated."""

import json

import numpy as np

from service.app.trajectory_messages import MAX_MESSAGE_BYTES, chunk_messages
from service.planner.result import Trajectory
from service.planner.streaming import TrajectoryChunk


def chunk(index: int, samples: int, dof: int, offset_s: float = 0.0) -> TrajectoryChunk:
    rng = np.random.default_rng(index)
    values = -rng.uniform(0.1, 1.0, (samples, dof)) / 3  # 17 significant digits and a sign: the longest JSON floats
    times = offset_s + np.linspace(0.0, 3.0, samples) / 7
    return TrajectoryChunk(index, Trajectory(times, values, values, values, "toppra-spline"), values[[0, -1]],
                           False, 1.0)


def test_long_chunks_split_below_one_mebibyte_and_join_without_repeats():
    names = tuple(f"joint_{k}" for k in range(7))
    first, second = chunk(0, 9000, 7), chunk(1, 5000, 7, offset_s=3.0 / 7)
    messages = chunk_messages(first, names, "r") + chunk_messages(second, names, "r")
    sizes = [len(json.dumps({**m, "seq": 10**6}).encode()) for m in messages]
    assert max(sizes) < MAX_MESSAGE_BYTES and len(messages) > 2
    assert [m["part"] for m in messages if m["chunk"] == 0] == list(range(messages[0]["parts"]))
    points = [p for m in messages for p in m["points"]]
    assert len(points) == 9000 + 5000 - 1  # the second chunk's first point is the first chunk's last
    times = [p["time_from_start_s"] for p in points]
    assert np.all(np.diff(times) > 0)
    assert all(m["joint_names"] == list(names) and m["type"] == "trajectory" for m in messages)
    np.testing.assert_array_equal([p["positions"] for p in points[:9000]], first.trajectory.positions_rad)
