"""The one place where errors become HTTP responses: C2GError → 4xx (415 for a body that is not JSON, 503 when
busy or when only an unreachable shared store knows a workspace), bad bodies → 422 with a short readable detail,
anything else → plain 500. Every error body has the one shape ``{"detail": "<text>"}`` (validation errors add
``errors``), documented as ``ErrorResponse`` and ``ValidationErrorResponse`` in the OpenAPI schema
(``service.app.openapi``)."""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.requests import ClientDisconnect

from service.app.cache import UnknownWorkspaceError
from service.app.content_type import UnsupportedMediaTypeError
from service.app.planning import NoModelError
from service.app.pool import ServiceBusyError
from service.app.workspace_store import StoreUnavailableError
from service.errors import C2GError, UnknownRobotError

logger = logging.getLogger(__name__)

# Most specific first; the first match decides the status code.
STATUS_BY_ERROR: tuple[tuple[type[C2GError], int], ...] = (
    (UnknownRobotError, 404),
    (UnknownWorkspaceError, 404),
    (NoModelError, 404),
    (ServiceBusyError, 503),
    (StoreUnavailableError, 503),
    (UnsupportedMediaTypeError, 415),
    (C2GError, 422),
)


def status_code_for(error: Exception) -> int:
    """The HTTP status a domain error maps to."""
    for error_type, status_code in STATUS_BY_ERROR:
        if isinstance(error, error_type):
            return status_code
    return 422


def error_headers(error: Exception) -> dict[str, str] | None:
    """Retry-After for ServiceBusyError and StoreUnavailableError, else none."""
    if isinstance(error, ServiceBusyError | StoreUnavailableError):
        return {"Retry-After": str(error.retry_after_s)}
    return None


def validation_detail(errors: list[dict]) -> str:
    """``loc: message`` per pydantic error, joined by '; ' (without echoing the input, which may be huge)."""
    parts = []
    for error in errors[:10]:
        location = ".".join(str(part) for part in error.get("loc", ()) if part != "body")
        message = error.get("msg", "invalid")
        if error.get("type") == "value_error":  # our validators' own words, without pydantic's "Value error, "
            message = message.removeprefix("Value error, ")
        parts.append(f"{location or 'body'}: {message}")
    if len(errors) > 10:
        parts.append(f"... and {len(errors) - 10} more errors")
    return "; ".join(parts)


async def handle_c2g_error(request: Request, exc: Exception) -> JSONResponse:
    """A domain error: 4xx with ``{"detail": <the error's message>}``."""
    return JSONResponse(status_code=status_code_for(exc), content={"detail": str(exc)}, headers=error_headers(exc))


async def handle_validation_error(request: Request, exc: Exception) -> JSONResponse:
    """A malformed body: 422 with a readable ``detail`` and the pydantic ``errors`` (loc, msg, type; no input)."""
    errors = exc.errors()
    brief = [{"loc": list(e.get("loc", ())), "msg": e.get("msg", ""), "type": e.get("type", "")} for e in errors[:50]]
    return JSONResponse(status_code=422, content={"detail": validation_detail(errors), "errors": brief})


async def handle_unexpected_error(request: Request, exc: Exception) -> JSONResponse:
    """A bug: log the traceback server-side, answer 500 without one."""
    logger.exception("unhandled error on %s %s", request.method, request.url.path)
    return JSONResponse(status_code=500, content={"detail": "internal server error"})


CLIENT_CLOSED = 499
"""Logged for a request whose client left before its body arrived (nobody reads the answer; nginx's convention)."""


async def handle_client_disconnect(request: Request, exc: Exception) -> Response:
    """The client went away while its body was being read: nothing to answer, nothing to log as an error."""
    logger.info("client left during the body of %s %s", request.method, request.url.path)
    return Response(status_code=CLIENT_CLOSED)


def register_exception_handlers(app: FastAPI) -> None:
    """Install the handlers on ``app`` (called once by ``create_app``)."""
    app.add_exception_handler(ClientDisconnect, handle_client_disconnect)
    app.add_exception_handler(C2GError, handle_c2g_error)
    app.add_exception_handler(RequestValidationError, handle_validation_error)
    app.add_exception_handler(Exception, handle_unexpected_error)
