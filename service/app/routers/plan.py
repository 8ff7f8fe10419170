"""Planning and the learned cost-to-go: ``POST /plan`` and ``POST /cost``."""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from collections.abc import AsyncIterator

from fastapi import APIRouter, Request, Response
from pydantic import BaseModel

from service.app.body import read_raw_json_body, validate_json_body
from service.app.dependencies import service_state
from service.app.planning import PlanCancelled, run_check, run_cost, run_plan
from service.app.requests import CheckRequest, CostRequest, PlanRequest
from service.app.schemas import CheckResponse, CostResponse, PlanResponse

router = APIRouter(tags=["planning"])

CLIENT_CLOSED = 499
"""Status logged for a plan whose client went away (nobody reads the answer; nginx's convention)."""

ERRORS = {404: {"description": "Unknown robot or workspace (or no model, for /cost); the detail lists the "
                               "valid choices."},
          413: {"description": "Body larger than C2G_MAX_BODY_BYTES."},
          422: {"description": "Malformed request: the detail names what was expected."},
          503: {"description": "Every planning slot is busy, or the workspace id is not on this worker and the "
                               "shared store (C2G_REDIS_URL) is unreachable; see Retry-After."}}


async def _stop_on_disconnect(request: Request, stop: threading.Event) -> None:
    """Set ``stop`` once the server says the client disconnected. The body has been read, so the next message the
    server delivers is ``http.disconnect``; it blocks until then, so nothing polls while the plan runs."""
    while (await request.receive())["type"] != "http.disconnect":
        pass
    stop.set()


WATCH_AFTER_S = 0.05
"""A request starts watching for its client's disconnect once it has waited this long for its answer (s): most
plans are done sooner, even queued behind others at full load, and for them the watcher (a task started and
cancelled) would be the event loop's work for nothing. A client that left earlier is noticed at this mark."""


@contextlib.asynccontextmanager
async def _stop_when_client_leaves(request: Request) -> AsyncIterator[threading.Event]:
    """An event set once the client disconnects (looked for from WATCH_AFTER_S on); start it after the body is
    read."""
    stop = threading.Event()
    watcher: asyncio.Task | None = None

    def watch() -> None:
        nonlocal watcher
        watcher = asyncio.ensure_future(_stop_on_disconnect(request, stop))

    timer = asyncio.get_running_loop().call_later(WATCH_AFTER_S, watch)
    try:
        yield stop
    finally:
        timer.cancel()
        if watcher is not None:
            watcher.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await watcher


@router.post("/plan", summary="Plan a collision-free path", responses=ERRORS, response_model=PlanResponse)
async def post_plan(request: Request) -> Response:
    """Plan from ``start`` to ``goal`` (or the best of ``goals``). Outcomes (collision, no path, timeout) are 200
    with a ``status``; every returned edge passed the FCL check. ``timeout_ms`` counts from the request's arrival
    (reading the body, building an inline workspace and the plan all count against it). A client that disconnects
    stops its plan, which frees the planning slot within about WATCH_AFTER_S (50 ms)."""
    state = service_state(request)
    submitted = time.perf_counter()
    with state.pool.reserve() as slot:
        raw = await read_raw_json_body(request)
        async with _stop_when_client_leaves(request) as stop:
            try:  # one pool job parses, plans and encodes the answer: one thread hop, no JSON work on the loop
                answer = await slot.run(lambda: _json_answer(run_plan(state, validate_json_body(PlanRequest, raw),
                                                                      submitted, cancelled=stop)))
            except PlanCancelled:  # the client left before the plan started: nobody reads this
                return Response(status_code=CLIENT_CLOSED)
        if stop.is_set():  # set only by the watcher: the client left mid-plan, so the access log and metrics say 499
            return Response(status_code=CLIENT_CLOSED)
        return answer


def _json_answer(answer: BaseModel) -> Response:
    """``answer`` encoded as JSON in the calling (pool) thread, so that the event loop only sends bytes."""
    return Response(answer.model_dump_json(), media_type="application/json")


@router.post("/cost", summary="Learned cost-to-go for many pairs", responses=ERRORS, response_model=CostResponse)
async def post_cost(request: Request) -> Response:
    """f(start, goal) (rad) from the workspace's generated weights, for task planners choosing among goals."""
    state = service_state(request)
    with state.pool.reserve() as slot:
        raw = await read_raw_json_body(request)
        return await slot.run(lambda: _json_answer(run_cost(state, validate_json_body(CostRequest, raw))))


@router.post("/check", summary="Collision flags for many configurations", responses=ERRORS,
             response_model=CheckResponse)
async def post_check(request: Request) -> Response:
    """True per configuration where the robot collides (FCL, exact) with the workspace, the table or itself: for
    validating states before planning, or drawing C-space obstacles. Configurations are checked in order until
    ``timeout_ms`` (counted from the request's arrival): ``checked`` says how many were, ``complete`` whether all."""
    state = service_state(request)
    submitted = time.perf_counter()
    with state.pool.reserve() as slot:
        raw = await read_raw_json_body(request)
        async with _stop_when_client_leaves(request) as stop:
            answer = await slot.run(lambda: _json_answer(run_check(state, validate_json_body(CheckRequest, raw),
                                                                   submitted, cancelled=stop)))
        if stop.is_set():
            return Response(status_code=CLIENT_CLOSED)
        return answer
