"""``/plan/stream``: plans over a WebSocket; waypoints stream as FCL-validated path rows, then a result.

Client → server: a plan request (``POST /plan``'s body, optional ``"type": "plan"`` and ``request_id``) or
``{"type": "cancel", "request_id"}``. Server → client: ``waypoint`` (request_id, seq, q), ``result`` (the
``POST /plan`` fields without waypoints), ``cancelled`` (request_id, waypoints_sent) and ``error`` (request_id,
status_code, detail; retry_after_s with 503) messages. Several requests may run on one connection; errors leave
it open: a message that is not JSON, is nested deeper than MAX_JSON_DEPTH (checked before parsing) or is a binary
frame that is not UTF-8 gets a 422 error message. A bug closes the connection with 1011 (traceback logged).

Waypoints are forwarded as the planner reports FCL-validated rows (``Planner.plan``'s ``on_validated_prefix``,
from the pool thread onto this loop with ``call_soon_threadsafe``): with ``smooth: false`` and one goal, the
descent's validated prefix streams while the plan still runs; otherwise the final path streams when it is done.
Streamed rows are always a prefix of the result's path; a plan that fails after streaming some says so in its
result (no path). A cancel, or the client's disconnect, sets the plan's stop signal: the planner returns within
a few milliseconds and frees its slot; the ``cancelled`` message is sent once it has (waypoints_sent: how many
waypoint messages went out first). A disconnect also drops whatever was still to be sent.

With ``"stream": "trajectory"`` the plan runs as ``service.planner.streaming.plan_streamed``: instead of waypoints,
``trajectory`` messages (``service.app.trajectory_messages``: joint names, points with positions, velocities,
accelerations and times from the motion's start, each message below 1 MiB) carry time-parameterised chunks as they
are certified, the first one early, a later one replacing the previous one's tail from its ``replaces_from_s`` with
the velocity carried (or joining at rest; ``options.joins`` ``"at_rest"``: every later one at rest, another value a
422 error naming ``options.joins``); the result adds ``reached_goal``, ``stopped_at``, ``chunks``,
``velocity_joins``, ``rest_joins`` and ``motion_duration_s`` and holds the whole path's ``waypoints`` (its
``times`` is null). ``cancelled`` then counts trajectory messages in ``waypoints_sent``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import threading
import time
from typing import Any

import numpy as np
from fastapi import APIRouter, WebSocket
from pydantic import ValidationError
from starlette.websockets import WebSocketDisconnect

from service.app.content_type import MalformedBodyError, decode_utf8, parse_json_text
from service.app.errors import status_code_for, validation_detail
from service.app.limits import AUTH_PROTOCOL_SCOPE_KEY, WEBSOCKET_KEY_PROTOCOL
from service.app.planning import PlanCancelled, run_plan
from service.app.pool import PlanSlot, ServiceBusyError
from service.app.requests import StreamPlanRequest
from service.app.state import ServiceState
from service.app.trajectory_messages import chunk_messages
from service.app.workspace_store import StoreUnavailableError
from service.errors import C2GError
from service.planner.streaming import TrajectoryChunk

logger = logging.getLogger(__name__)
router = APIRouter(tags=["planning"])

INLINE_PARSE_CHARS = 64 * 1024
"""Messages up to this size (cancels, plans in cached workspaces) are parsed on the event loop at once."""


class StreamSession:
    """The plans of one WebSocket connection, each an asyncio task keyed by request_id."""

    def __init__(self, websocket: WebSocket, state: ServiceState) -> None:
        self.websocket, self.state = websocket, state
        self.tasks: dict[str, tuple[asyncio.Task, threading.Event]] = {}
        self._send_lock = asyncio.Lock()
        self._counter = 0
        self.closed = False

    async def send(self, message: dict[str, Any]) -> None:
        async with self._send_lock:
            await self.websocket.send_text(json.dumps(message))

    async def error(self, request_id: str | None, status_code: int, detail: str, **extra: Any) -> None:
        await self.send({"type": "error", "request_id": request_id, "status_code": status_code, "detail": detail,
                         **extra})

    async def receive(self, message: dict[str, Any]) -> None:
        """One ``websocket.receive`` frame: text, or binary that must be UTF-8 JSON (422 otherwise)."""
        text = message.get("text")
        if text is None:
            data = message.get("bytes") or b""
            if len(data) > self.state.settings.max_body_bytes:
                await self._too_large()
                return
            try:
                text = decode_utf8(data, "binary message")
            except MalformedBodyError as error:
                await self.error(None, 422, str(error))
                return
        await self.handle(text)

    async def _too_large(self) -> None:
        await self.error(None, 413, f"message exceeds {self.state.settings.max_body_bytes} bytes (C2G_MAX_BODY_BYTES)")

    async def handle(self, text: str) -> None:
        """One client message: start a plan, cancel one, or answer an error (the connection stays open). The JSON
        nesting depth is checked before parsing (MAX_JSON_DEPTH), and whatever the parser refuses is a 422.

        A message longer than INLINE_PARSE_CHARS can only be a plan request: it takes a plan slot first (503 when
        none is free) and is parsed in the slot's thread, so large messages are bounded like ``POST /plan``'s
        bodies and never block the event loop; the plan then runs in that slot."""
        limit = self.state.settings.max_body_bytes
        if len(text) > limit or (not text.isascii() and len(text.encode("utf-8", "surrogatepass")) > limit):
            await self._too_large()
            return
        slot = None
        if len(text) > INLINE_PARSE_CHARS:
            try:
                slot = self.state.pool.acquire()
            except ServiceBusyError as error:
                await self.error(None, 503, str(error), retry_after_s=error.retry_after_s)
                return
        try:
            await self._dispatch(text, slot)
        finally:
            if slot is not None and not slot.handed_over:
                slot.close()

    async def _dispatch(self, text: str, slot: PlanSlot | None) -> None:
        def parse() -> Any:
            return parse_json_text(text, "message", expected="a plan request or a cancel")

        try:
            raw = parse() if slot is None else await slot.run(parse)
        except MalformedBodyError as error:
            await self.error(None, 422, str(error))
            return
        if not isinstance(raw, dict):
            await self.error(None, 422, f"message must be a JSON object; got {type(raw).__name__}")
            return
        request_id = raw.get("request_id")
        kind = raw.get("type", "plan")
        if kind == "cancel":
            await self.cancel(request_id)
        elif kind == "plan":
            await self.start(raw, slot)
        else:
            await self.error(request_id if isinstance(request_id, str) else None, 422,
                             f"unknown message type {kind!r}; expected one of: plan, cancel")

    async def start(self, raw: dict, slot: PlanSlot | None = None) -> None:
        """Validate a plan request (in ``slot``'s thread when given) and start it; the task takes over ``slot``."""
        given = raw.get("request_id")
        try:
            request = (StreamPlanRequest.model_validate(raw) if slot is None
                       else await slot.run(lambda: StreamPlanRequest.model_validate(raw)))
        except ValidationError as error:
            await self.error(given if isinstance(given, str) else None, 422, validation_detail(error.errors()))
            return
        request_id = request.request_id
        if request_id is None:
            self._counter += 1
            request_id = f"auto-{self._counter}"
        if request_id in self.tasks:
            await self.error(request_id, 409, f"request_id {request_id!r} is already running on this connection; "
                             f"expected a new id")
            return
        cancelled = threading.Event()
        if slot is not None:
            slot.handed_over = True
        task = asyncio.create_task(self._run(request_id, request, cancelled, slot))
        if slot is not None:  # also when the task is cancelled before it starts
            task.add_done_callback(lambda _: slot.close())
        self.tasks[request_id] = (task, cancelled)
        task.add_done_callback(lambda _: self.tasks.pop(request_id, None))

    async def cancel(self, request_id: Any) -> None:
        entry = self.tasks.get(request_id) if isinstance(request_id, str) else None
        if entry is None:
            running = ", ".join(self.tasks) or "none"
            await self.error(request_id if isinstance(request_id, str) else None, 404,
                             f"unknown request_id {request_id!r}; expected one of the running requests: {running}")
            return
        _, cancelled = entry
        cancelled.set()  # the planner stops at its next check; _run then confirms with a "cancelled" message

    async def _run(self, request_id: str, request: StreamPlanRequest, cancelled: threading.Event,
                   slot: PlanSlot | None = None) -> None:
        submitted = time.perf_counter()
        loop = asyncio.get_running_loop()
        reported: asyncio.Queue[list[list[float]] | list[dict] | None] = asyncio.Queue()
        sent = 0
        trajectory = request.stream == "trajectory"

        def on_validated_prefix(rows: np.ndarray) -> None:  # in the pool thread
            with contextlib.suppress(RuntimeError):  # a closed loop (shutdown): nobody to send to
                loop.call_soon_threadsafe(reported.put_nowait, rows.tolist())

        def on_chunk(chunk: TrajectoryChunk) -> None:  # in the pool thread: the messages are built here
            messages = chunk_messages(chunk, self.state.robot(request.robot).joint_names, request_id)
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(reported.put_nowait, messages)

        async def forward() -> None:
            nonlocal sent
            while (items := await reported.get()) is not None:
                for item in items:
                    if cancelled.is_set():
                        return
                    if trajectory:
                        await self.send({**item, "seq": sent})
                    else:
                        await self.send({"type": "waypoint", "request_id": request_id, "seq": sent, "q": item})
                    sent += 1

        forwarder = asyncio.create_task(forward())
        try:
            try:
                try:
                    if slot is None:
                        slot = self.state.pool.acquire()
                    response = await slot.run(
                        lambda: run_plan(self.state, request, submitted, cancelled,
                                         None if trajectory else on_validated_prefix,
                                         on_chunk if trajectory else None))
                finally:  # rows reported before the job ended are queued ahead of its result
                    reported.put_nowait(None)
                    if slot is not None:
                        slot.close()
                await forwarder
                if cancelled.is_set():
                    raise PlanCancelled
                if response.status == "success" and not trajectory:  # normally all sent already (a prefix)
                    for q in response.waypoints[sent:]:
                        if cancelled.is_set():
                            raise PlanCancelled
                        await self.send({"type": "waypoint", "request_id": request_id, "seq": sent, "q": q})
                        sent += 1
                summary = response.model_dump(exclude=set() if trajectory else {"waypoints"})
                await self.send({"type": "result", "request_id": request_id, **summary})
            except (asyncio.CancelledError, PlanCancelled):
                if cancelled.is_set() and not self.closed:  # a client cancel (not a disconnect): confirm it
                    await self.send({"type": "cancelled", "request_id": request_id, "waypoints_sent": sent})
            except (ServiceBusyError, StoreUnavailableError) as error:
                await self.error(request_id, 503, str(error), retry_after_s=error.retry_after_s)
            except C2GError as error:
                await self.error(request_id, status_code_for(error), str(error))
            except Exception:
                logger.exception("unhandled error in /plan/stream request %s", request_id)
                await self.error(request_id, 500, "internal server error")
        except Exception:  # the client went away while we were sending
            if not self.closed:
                logger.debug("send failed on /plan/stream request %s", request_id, exc_info=True)
        finally:
            forwarder.cancel()

    def close(self) -> None:
        """The client disconnected: stop every plan of this connection (each planner returns within milliseconds
        and frees its slot)."""
        self.closed = True
        for task, cancelled in list(self.tasks.values()):
            cancelled.set()
            task.cancel()


@router.websocket("/plan/stream")
async def plan_stream(websocket: WebSocket) -> None:
    state: ServiceState = websocket.app.state.service
    # a browser that offered the API key as a subprotocol (c2g.bearer.<key>) needs it selected in the answer: the
    # one that matched the key (APIKeyMiddleware notes it), never another; without a key set, the first offered
    protocol = websocket.scope.get(AUTH_PROTOCOL_SCOPE_KEY)
    if protocol is None and state.settings.api_key is None:
        protocol = next((p for p in websocket.scope.get("subprotocols", ()) if p.startswith(WEBSOCKET_KEY_PROTOCOL)),
                        None)
    await websocket.accept(subprotocol=protocol)
    session = StreamSession(websocket, state)
    state.metrics.websockets.inc()
    try:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                break
            await session.receive(message)
    except WebSocketDisconnect:
        pass
    except Exception:  # a bug: log it and close properly (1011) rather than leave it to the ASGI server
        logger.exception("unhandled error on /plan/stream; closing the connection with 1011")
        session.close()
        with contextlib.suppress(Exception):  # the client may be gone already
            await websocket.close(code=1011, reason="internal server error")
    finally:
        session.close()
        state.metrics.websockets.dec()
