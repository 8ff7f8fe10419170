"""The client's models and request builder are pinned to the server's: StageTimings field for field, the plan
options of ``plan_request`` those of the API's PlanOptionsSpec (names, and None: the server's default)."""

from __future__ import annotations

import inspect
from dataclasses import fields

from c2g_client import C2GClient, PlanResult, StageTimings

from service.app.requests import PlanOptionsSpec, PlanRequest
from service.planner import stages

ROUTING = ("robot", "workspace", "start", "goal", "goals")
"""``plan_request``'s parameters before the options."""


def test_stage_timings_are_the_servers() -> None:
    assert [f.name for f in fields(StageTimings)] == [f.name for f in fields(stages.StageTimings)]
    raw = stages.StageTimings(queue=1.0, descent=2.0, total=5.0).as_dict()
    parsed = StageTimings.from_json({**raw, "future_stage": 3.0})  # a newer server's key is left out
    assert parsed.as_dict() == raw and parsed.ik is None


def test_plan_request_takes_every_api_option_and_nothing_else() -> None:
    parameters = inspect.signature(C2GClient.plan_request).parameters
    options = [name for name in parameters if name not in ROUTING]
    assert options == list(PlanOptionsSpec.model_fields)
    assert all(parameters[name].default is None for name in options)
    assert C2GClient.plan_request("planar2", "ws", [0.0, 0.0], [1.0, 1.0])["options"] == {}
    every = {name: getattr(PlanOptionsSpec(), name) for name in options}
    every["sample_interval_s"] = 0.05  # None means "not given"
    body = C2GClient.plan_request("planar2", "ws", [0.0, 0.0], [1.0, 1.0], **every)
    assert body["options"] == every
    PlanRequest.model_validate(body)  # the server takes it as it is


def test_a_failed_plan_names_its_stage() -> None:
    raw = {"status": "no_path", "planner": "none", "waypoints": [], "length": 0.0, "goal_index": None,
           "workspace_id": "ws", "predicted_cost": None, "timing_ms": {"descent": 1.5, "repair": 98.0, "total": 100.0},
           "failed_stage": "repair", "message": "descent stopped (stall); RRT-Connect found no path"}
    result = PlanResult.from_json(raw)
    assert not result.success and result.failed_stage == "repair" and result.timing_ms.repair == 98.0
    assert PlanResult.from_json({**raw, "failed_stage": None}).failed_stage is None
