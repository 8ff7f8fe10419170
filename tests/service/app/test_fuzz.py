"""Schemathesis against a real ``c2g-serve``: generated requests for every operation of ``/openapi.json``, then
stateful sequences along its links, then a crash canary.

Bounded and seeded (EXAMPLES_PER_OPERATION per operation, STATEFUL_SCENARIOS scenarios; well under a minute).
Every answer must be no 5xx, a status the schema documents, of a documented content type and matching its
documented schema. The server runs with an API key (sent with every generated request); 401 is checked apart.
The longer run (≥ 5,000 cases) is the ``st run`` command in docs/service.md, "Fuzzing".
"""

from __future__ import annotations

import contextlib

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis.errors import FlakyStrategyDefinition, Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_schema_conformance,
    status_code_conformance,
)
from schemathesis.core.failures import FailureGroup

from .conftest import API_LIMITS, RunningServer

API_KEY = "fuzz-key"
AUTH = {"Authorization": f"Bearer {API_KEY}"}
SEED = 20261216
EXAMPLES_PER_OPERATION = 15
STATEFUL_SCENARIOS = 30
REQUEST_TIMEOUT_S = 30.0
CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance, response_schema_conformance]
FUZZ_SETTINGS = settings(max_examples=EXAMPLES_PER_OPERATION, deadline=None, database=None, derandomize=False,
                         suppress_health_check=list(HealthCheck), phases=[Phase.explicit, Phase.generate,
                                                                          Phase.shrink])


@pytest.fixture(scope="module")
def fuzz_server(launch_server) -> RunningServer:
    """Its own server (the shared one's state is left alone): the API's small limits, and an API key."""
    return launch_server(**API_LIMITS, C2G_API_KEY=API_KEY)


@pytest.fixture(scope="module")
def fuzz_schema(fuzz_server: RunningServer):
    schema = schemathesis.openapi.from_url(f"{fuzz_server.base_url}/openapi.json", headers=AUTH, timeout=30)
    schema.config.update(base_url=fuzz_server.base_url, headers=AUTH, request_timeout=REQUEST_TIMEOUT_S)
    return schema


def fuzz_operation(operation, mode: GenerationMode, calls: list[str]) -> None:
    """EXAMPLES_PER_OPERATION seeded cases of one operation, each called and checked (Hypothesis shrinks a
    failure to a small case)."""
    @FUZZ_SETTINGS
    @seed(SEED)
    @given(case=operation.as_strategy(generation_mode=mode))
    def check(case) -> None:
        calls.append(operation.label)
        case.call_and_validate(checks=CHECKS)

    check()


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE], ids=["positive", "negative"])
def test_generated_requests_conform(fuzz_schema, mode: GenerationMode) -> None:
    """Every operation: valid requests (positive) and requests the schema calls invalid (negative)."""
    calls: list[str] = []
    failures = []
    operations = [result.ok() for result in fuzz_schema.get_all_operations()]
    for operation in operations:
        try:
            fuzz_operation(operation, mode, calls)
        except Unsatisfiable:  # negative: nothing in this operation's request can be made invalid
            assert mode == GenerationMode.NEGATIVE, operation.label
        except (Exception, FailureGroup) as error:  # report every operation's failure, not only the first
            failures.append(f"{operation.label}: {error}")
    # negative cases need something to break: every body can be, an unconstrained path string cannot
    expected = {o.label for o in operations if mode == GenerationMode.POSITIVE or "requestBody" in o.definition.raw}
    assert len(operations) >= 18 and len(expected) >= 6 and expected <= set(calls), sorted(expected - set(calls))
    print(f"{mode.value}: {len(calls)} cases over {len(set(calls))} operations")
    assert not failures, f"{len(failures)} of {len(operations)} operations failed ({len(calls)} cases):\n" + \
        "\n\n".join(failures)


def test_stateful_sequences_conform(fuzz_schema) -> None:
    """Chains along the schema's links (a created workspace's id into GET/DELETE /workspaces/{id}, ...)."""
    failures: list[str] = []
    validated = []

    class Machine(fuzz_schema.as_state_machine()):
        def validate_response(self, response, case, additional_checks=None, **kwargs) -> None:
            validated.append(case.operation.label)
            try:
                case.validate_response(response, checks=CHECKS)
            except Exception as error:  # recorded, not raised: Hypothesis would replay the steps
                failures.append(f"{case.method} {case.formatted_path}: {error}")

    # the rules on offer depend on the server's answers (201 for a new workspace, 200 once cached), so Hypothesis
    # may find a replayed scenario "flaky" and stop early; every answer until then was checked all the same
    with contextlib.suppress(FlakyStrategyDefinition):
        Machine.run(settings=settings(max_examples=STATEFUL_SCENARIOS, stateful_step_count=6, deadline=None,
                                      database=None, suppress_health_check=list(HealthCheck),
                                      phases=[Phase.generate]))
    assert not failures, f"{len(failures)} stateful steps failed:\n" + "\n\n".join(failures[:5])
    assert len(validated) >= 30, f"only {len(validated)} stateful steps ran"
    assert any("/workspaces/{workspace_id}" in label for label in validated), "no link into a created workspace"


def test_every_secured_operation_answers_401_as_documented(fuzz_schema, fuzz_server: RunningServer) -> None:
    """Without the key: 401 with the documented body and WWW-Authenticate, on every operation that says so."""
    checked = 0
    for result in fuzz_schema.get_all_operations():
        operation = result.ok()
        if "401" not in operation.definition.raw["responses"]:
            continue
        path = operation.path.replace("{name}", "planar2").replace("{workspace_id}", "0")
        response = httpx.request(operation.method.upper(), f"{fuzz_server.base_url}{path}", timeout=30)
        assert response.status_code == 401, (operation.label, response.text)
        assert response.headers["www-authenticate"] == "Bearer"
        assert set(response.json()) == {"detail"} and "API key" in response.json()["detail"]
        checked += 1
    assert checked >= 15


def test_the_server_survived(fuzz_server: RunningServer) -> None:
    """Crash canary (runs last): the same process is alive and still answers."""
    assert fuzz_server.process.poll() is None, f"the server exited:\n{fuzz_server.log()[-5000:]}"
    assert httpx.get(f"{fuzz_server.base_url}/healthz", timeout=10).json() == {"status": "ok"}
    assert httpx.get(f"{fuzz_server.base_url}/robots", headers=AUTH, timeout=10).status_code == 200
    assert "Exception in ASGI application" not in fuzz_server.log()
