"""plan()'s cooperative stop signal and its validated-prefix progress callback, on real scenes (FCL, OMPL, ONNX)."""

import threading
import time

import numpy as np
import pytest

from service.collision.motion import check_motions_validated
from service.planner import Planner, PlanOptions, PlanStatus
from tests.service.planner.conftest import VALIDATION, assert_valid_path, far_apart_queries

START_EAST = np.array([0.0, 0.0])
GOAL_WEST = np.array([np.pi - 1e-3, 0.0])  # walled off from START_EAST: every stage runs to the deadline


class Recorder:
    """An ``on_validated_prefix`` that checks, at every call, that everything reported so far is FCL-valid (the edges
    new at this call, and the one joining them to the rows before)."""

    def __init__(self, scene, start) -> None:
        self.scene, self.start = scene, np.asarray(start)
        self.rows: list[np.ndarray] = []
        self.calls = 0

    def __call__(self, rows: np.ndarray) -> None:
        assert rows.ndim == 2 and rows.shape[1] == self.scene.robot.dof and len(rows) >= 1
        if not self.rows:
            np.testing.assert_array_equal(rows[0], self.start)
        known = len(self.rows)  # edges before the last known row were checked at earlier calls
        self.rows.extend(rows)
        self.calls += 1
        path = self.path[max(known - 1, 0):]
        colliding = check_motions_validated(self.scene.exact, path[:-1], path[1:], VALIDATION)
        assert not colliding.any(), f"reported edges {known - 1 + np.flatnonzero(colliding)} collide under FCL"

    @property
    def path(self) -> np.ndarray:
        return np.array(self.rows).reshape(-1, self.scene.robot.dof)


def stop_after(seconds: float) -> threading.Event:
    event = threading.Event()
    timer = threading.Timer(seconds, event.set)
    timer.daemon = True
    timer.start()
    return event


@pytest.mark.parametrize("options", [PlanOptions(timeout_ms=5000), PlanOptions(timeout_ms=5000, smooth=False),
                                     PlanOptions(timeout_ms=5000, use_model=False)],
                         ids=["smooth", "no-smooth", "rrtconnect-only"])
def test_a_stop_ends_a_long_plan_promptly_as_cancelled(walled_scene, options):
    streams = not options.smooth and options.use_model
    recorder = Recorder(walled_scene, START_EAST)
    if streams:  # stop once the descent's validated prefix has streamed (when depends on the machine's speed)
        stop, stopped_at = threading.Event(), []

        def record_then_stop(rows):
            recorder(rows)
            if not stop.is_set():
                stopped_at.append(time.perf_counter())
                stop.set()

        report = record_then_stop
    else:
        stop, report = stop_after(0.2), recorder
    began = time.perf_counter()
    result = Planner(walled_scene, options).plan(START_EAST, GOAL_WEST, stop=stop.is_set, on_validated_prefix=report)
    ended = time.perf_counter()
    assert result.status is PlanStatus.CANCELLED and result.status == "cancelled"
    assert result.waypoints.shape == (0, 2) and "stopped by the caller" in result.message
    if streams:
        assert len(recorder.rows) >= 2  # the descent's validated prefix streamed before the stop
        assert ended - stopped_at[0] < 1.3, ended - stopped_at[0]  # the deadline was 5 s
    else:
        assert 0.19 < ended - began < 1.5, ended - began  # the deadline was 5 s
        assert recorder.calls == 0  # only the final path is reported, and there is none


def test_a_stop_set_before_the_call_plans_nothing(planar2_scenes):
    scene = planar2_scenes[0]
    (start, goal), = far_apart_queries(scene, 1, np.random.default_rng(5))
    stop = threading.Event()
    stop.set()
    result = Planner(scene, PlanOptions()).plan(start, goal, stop=stop.is_set)
    assert result.status is PlanStatus.CANCELLED and len(result.waypoints) == 0
    assert result.timings_ms.descent == 0.0 and result.timings_ms.total < 100


@pytest.mark.parametrize("smooth", [False, True])
def test_reported_rows_are_fcl_valid_prefixes_and_add_up_to_the_path(planar2_scenes, smooth):
    rng = np.random.default_rng(11)
    streamed_early = 0
    for scene in planar2_scenes:
        planner = Planner(scene, PlanOptions(smooth=smooth))
        for start, goal in far_apart_queries(scene, 3, rng):
            recorder = Recorder(scene, start)
            result = planner.plan(start, goal, on_validated_prefix=recorder)
            assert result.success
            assert_valid_path(scene, result, start, goal)
            np.testing.assert_array_equal(recorder.path, result.waypoints)  # exactly the path, in order
            assert recorder.calls >= 1
            streamed_early += recorder.calls > 1
            unobserved = planner.plan(start, goal)  # reporting does not change the plan
            np.testing.assert_array_equal(unobserved.waypoints, result.waypoints)
    if smooth:  # a shortcut's cut pieces are validated run by run, each certified prefix reported as it passes
        assert streamed_early >= 1
    else:  # the descent checked each of its edges as it stepped: the whole path is certified, and reported, at once
        assert streamed_early == 0


def test_goal_sets_report_only_the_final_path(walled_scene):
    """With several goals another goal may replace a failed attempt's prefix: only the final path is reported."""
    inside, reachable = np.array([np.pi / 2, 0.0]), np.array([0.8, -0.5])
    recorder = Recorder(walled_scene, START_EAST)
    result = Planner(walled_scene, PlanOptions(timeout_ms=400, smooth=False)).plan(
        START_EAST, goals=[inside, GOAL_WEST, reachable], on_validated_prefix=recorder)
    assert result.success and result.goal_index == 2, result.message
    assert recorder.calls == 1
    np.testing.assert_array_equal(recorder.path, result.waypoints)


def test_a_shortcut_descent_that_fails_fcl_keeps_its_reported_prefix_and_repairs_from_it(planar2_scenes):
    """A 'descent path' whose straight edge collides: the certified prefix is reported and kept, RRT-Connect
    continues from its end, and the result extends exactly what was reported."""
    from service.planner.cost_functions import wrapped_difference
    from service.planner.planner import _Call

    scene = planar2_scenes[0]
    planner = Planner(scene, PlanOptions(timeout_ms=2000))
    rng = np.random.default_rng(3)
    for start, goal in far_apart_queries(scene, 20, rng):
        if check_motions_validated(scene.exact, start[None], goal[None], VALIDATION)[0]:
            break
    else:
        pytest.fail("expected a solvable query whose straight motion collides")
    recorder = Recorder(scene, start)
    call = _Call(report=recorder, single_goal=True)
    planner._descent_certified = lambda waypoints: None  # this made-up path's edge was never checked: validate it
    attempt = planner._smoothed_descent(np.stack([start, goal]), goal, time.perf_counter() + 2.0, call)
    assert attempt is not None and attempt.waypoints is not None, attempt and attempt.message
    assert attempt.planner.value == "c2g+rrtconnect" and "failed FCL validation" in attempt.message
    path = attempt.waypoints
    np.testing.assert_array_equal(path[0], start)
    continuous = np.asarray(scene.robot.continuous_joints, dtype=bool)
    np.testing.assert_allclose(wrapped_difference(path[-1], goal, continuous), 0.0, atol=1e-9)  # maybe a 2π lift
    assert not check_motions_validated(scene.exact, path[:-1], path[1:], VALIDATION).any()
    np.testing.assert_array_equal(recorder.path, path)  # everything reported, as a prefix, then the rest
