"""One definition of plan options: the API's ``PlanOptionsSpec`` and the planner's ``PlanOptions`` agree field for
field (``PLAN_OPTION_FIELDS``), on defaults and on what they accept; bad options are a 422 naming the field."""

from __future__ import annotations

from dataclasses import fields, is_dataclass, replace
from typing import Literal, get_args, get_origin

import httpx
import pytest
from pydantic import ValidationError

from service.app.requests import INTERNAL_PLAN_OPTIONS, PLAN_OPTION_FIELDS, PlanOptionsSpec
from service.app.settings import ServiceSettings
from service.errors import C2GError
from service.planner.options import JOIN_MODES, MAX_TIMEOUT_MS, PlanOptions

from .conftest import OPEN, OPEN_GOAL, OPEN_START

NUMBER_PROBES = (-1.0, 0.0, 1e-9, 0.5, 1.0, 1.0 + 1e-9, 10.0, 10.0 + 1e-6, 1000.0, MAX_TIMEOUT_MS,
                 MAX_TIMEOUT_MS + 1, None)
"""Values around every bound the options have (fractions, the sampling period, the deadline)."""
CHOICE_PROBES = ("velocity", "at_rest", "rest", "VELOCITY", "", None, 1.0, True)
"""Values for the options that take one of a few names (joins)."""


def _leaves(options, prefix: tuple[str, ...] = ()):
    """Every attribute path of ``options`` (into its stage options), less the fields the API does not expose."""
    for f in fields(options):
        if not prefix and f.name in INTERNAL_PLAN_OPTIONS:
            continue
        value = getattr(options, f.name)
        yield from _leaves(value, (*prefix, f.name)) if is_dataclass(value) else [(*prefix, f.name)]


def _planner_with(path: tuple[str, ...], value) -> PlanOptions:
    """PlanOptions() with the attribute at ``path`` set to ``value`` (its stage options rebuilt: they check it)."""
    if len(path) == 1:
        return replace(PlanOptions(), **{path[0]: value})
    stage = getattr(PlanOptions(), path[0])
    return replace(PlanOptions(), **{path[0]: replace(stage, **{path[1]: value})})


def _accepts(build) -> bool:
    try:
        build()
    except (C2GError, ValidationError, TypeError, ValueError):
        return False
    return True


def test_every_planner_option_is_an_api_option_or_named_internal() -> None:
    assert set(PlanOptionsSpec.model_fields) == set(PLAN_OPTION_FIELDS)
    assert sorted(_leaves(PlanOptions())) == sorted(PLAN_OPTION_FIELDS.values())
    assert {f.name for f in fields(PlanOptions)} >= INTERNAL_PLAN_OPTIONS


def test_defaults_are_the_planners() -> None:
    spec, planner = PlanOptionsSpec(), PlanOptions()
    for option, path in PLAN_OPTION_FIELDS.items():
        value = planner
        for name in path:
            value = getattr(value, name)
        assert getattr(spec, option) == value, option
    assert spec.plan_options() == planner


@pytest.mark.parametrize("option", sorted(PLAN_OPTION_FIELDS))
def test_the_api_accepts_what_the_planner_accepts(option: str) -> None:
    """Bounds agree: at and around every bound, the request model and the planner's options both accept or both
    refuse. One exception: above MAX_TIMEOUT_MS the service's cap refuses timeout_ms (C2G_MAX_TIMEOUT_MS, itself at
    most MAX_TIMEOUT_MS: its message names the setting), not the request model."""
    annotation = PlanOptionsSpec.model_fields[option].annotation
    probes = ((True, False) if annotation is bool else CHOICE_PROBES if get_origin(annotation) is Literal
              else NUMBER_PROBES)
    path = PLAN_OPTION_FIELDS[option]
    for value in probes:
        planner = _accepts(lambda value=value: _planner_with(path, value))
        api = _accepts(lambda value=value: PlanOptionsSpec.model_validate({option: value}))
        if option == "timeout_ms" and value is not None and value > MAX_TIMEOUT_MS:
            assert api and not planner
            assert not _accepts(lambda value=value: PlanOptionsSpec.model_validate({option: value}).plan_options())
            continue
        assert planner == api, (option, value, planner, api)


def test_the_join_modes_are_the_planners() -> None:
    assert get_args(PlanOptionsSpec.model_fields["joins"].annotation) == JOIN_MODES
    assert PlanOptionsSpec.model_validate({"joins": "at_rest"}).plan_options().joins == "at_rest"


def test_the_services_timeout_cap_is_within_the_planners() -> None:
    (bound,) = [m.le for m in ServiceSettings.model_fields["max_timeout_ms"].metadata if getattr(m, "le", None)]
    assert bound == MAX_TIMEOUT_MS


def test_api_options_reach_the_planner() -> None:
    spec = PlanOptionsSpec.model_validate({"timeout_ms": 250.0, "smooth": False, "velocity_scaling": 0.5,
                                           "acceleration_scaling": 0.25, "sample_interval_s": 0.1})
    options = spec.plan_options()
    assert (options.timeout_ms, options.smooth, options.fallback) == (250.0, False, True)
    assert (options.trajectory.velocity_scale, options.trajectory.acceleration_scale,
            options.trajectory.sample_interval_s) == (0.5, 0.25, 0.1)


@pytest.mark.parametrize(("options", "detail"), [
    ({"velocity_scaling": 0}, "options.velocity_scaling: Input should be greater than 0"),
    ({"acceleration_scaling": 1.5}, "options.acceleration_scaling: Input should be less than or equal to 1"),
    ({"sample_interval_s": 11}, "options.sample_interval_s: Input should be less than or equal to 10"),
    ({"use_model": 1}, "options.use_model: Input should be a valid boolean"),
    ({"joins": "rest"}, "options.joins: Input should be 'velocity' or 'at_rest'"),
    ({"smoothing": {"rounds": 2}}, "options.smoothing: Extra inputs are not permitted"),
])
def test_bad_options_are_422_naming_the_field(api_server, options: dict, detail: str) -> None:
    body = {"robot": "planar2", "workspace": OPEN, "start": OPEN_START, "goal": OPEN_GOAL, "options": options}
    response = httpx.post(f"{api_server.base_url}/plan", json=body, timeout=30)
    assert response.status_code == 422, response.text
    assert detail in response.json()["detail"]
