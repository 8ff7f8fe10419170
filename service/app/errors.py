"""The one place where library errors become HTTP responses: C2GError → 4xx, anything else → plain 500."""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from service.errors import C2GError, UnknownRobotError

logger = logging.getLogger(__name__)

# Most specific first; the first match decides the status code.
STATUS_BY_ERROR: tuple[tuple[type[C2GError], int], ...] = (
    (UnknownRobotError, 404),
    (C2GError, 422),
)


def status_code_for(error: Exception) -> int:
    """The HTTP status a domain error maps to."""
    for error_type, status_code in STATUS_BY_ERROR:
        if isinstance(error, error_type):
            return status_code
    return 422


async def handle_c2g_error(request: Request, exc: Exception) -> JSONResponse:
    """A domain error: 4xx with ``{"detail": <the error's message>}``."""
    return JSONResponse(status_code=status_code_for(exc), content={"detail": str(exc)})


async def handle_unexpected_error(request: Request, exc: Exception) -> JSONResponse:
    """A bug: log the traceback server-side, answer 500 without one."""
    logger.exception("unhandled error on %s %s", request.method, request.url.path)
    return JSONResponse(status_code=500, content={"detail": "internal server error"})


def register_exception_handlers(app: FastAPI) -> None:
    """Install the handlers on ``app`` (called once by ``create_app``)."""
    app.add_exception_handler(C2GError, handle_c2g_error)
    app.add_exception_handler(Exception, handle_unexpected_error)
