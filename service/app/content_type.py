"""How JSON request bodies and WebSocket messages must arrive: a JSON content type (else 415), UTF-8 (else 422),
nested at most MAX_JSON_DEPTH deep (else 422, before any parser recurses).

``require_json_content_type`` is the check every body route makes (``service.app.body`` for the heavy routes,
``JSONBodyRoute`` for the light ones, whose bodies FastAPI parses); ``parse_json_text`` is the WebSocket's parser.
"""

from __future__ import annotations

import email.message
import functools
import json
import re
from collections.abc import Callable, Coroutine
from typing import Any

import numpy as np
from fastapi import Request, Response
from fastapi.routing import APIRoute

from service.errors import C2GError

MAX_JSON_DEPTH = 32
"""Deepest accepted nesting of JSON arrays and objects; the deepest valid request (a depth image's camera_pose in
a plan's workspace) is 4 deep."""

_NOT_STRUCTURE = bytes(code for code in range(256) if code not in b'[]{}"')
_STRING = re.compile(rb'"[^"]*"')


class UnsupportedMediaTypeError(C2GError):
    """A body whose Content-Type is not JSON (→ 415)."""


class MalformedBodyError(C2GError):
    """A body or message that is not UTF-8, not JSON, or nested too deep (→ 422)."""


@functools.lru_cache(maxsize=256)  # clients send a handful of distinct values; parsing one costs tens of µs
def is_json_content_type(value: str) -> bool:
    """True for ``application/json`` and ``application/*+json``, with any parameters."""
    message = email.message.Message()
    message["content-type"] = value
    subtype = message.get_content_subtype()
    return message.get_content_maintype() == "application" and (subtype == "json" or subtype.endswith("+json"))


def require_json_content_type(request: Request) -> None:
    """UnsupportedMediaTypeError (→ 415) unless the request's Content-Type is JSON. A request without one passes
    only when it has no body (Content-Length 0 or neither Content-Length nor Transfer-Encoding), so that a missing
    body gets the 422 that names it."""
    value = request.headers.get("content-type")
    if value is None:
        length = request.headers.get("content-length")
        if length == "0" or (length is None and "transfer-encoding" not in request.headers):
            return
        raise UnsupportedMediaTypeError("missing Content-Type; expected application/json")
    if not is_json_content_type(value):
        raise UnsupportedMediaTypeError(f"unsupported Content-Type {value[:100]!r}; expected application/json")


def decode_utf8(raw: bytes, what: str = "request body") -> str:
    """``raw`` as text; MalformedBodyError (→ 422) naming the first bad byte when it is not UTF-8."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise MalformedBodyError(f"{what} is not valid UTF-8 (byte 0x{raw[error.start]:02x} at offset "
                                 f"{error.start}); expected UTF-8 JSON") from None


def json_nesting_depth(text: str) -> int:
    """How deep arrays and objects nest in the JSON ``text`` (0: a scalar), brackets inside strings not counted;
    linear time in C and numpy, no recursion (meant to run before a recursive parser): escaped backslashes and
    quotes are dropped, then everything but brackets and quotes, then the strings."""
    data = text.encode("utf-8", "surrogatepass")
    if b"[" not in data and b"{" not in data:
        return 0
    data = data.replace(b"\\\\", b"").replace(b'\\"', b"").translate(None, _NOT_STRUCTURE)
    data = _STRING.sub(b"", data).replace(b'"', b"")  # a last, unterminated string's brackets count
    if not data:
        return 0
    codes = np.frombuffer(data, dtype=np.uint8)
    steps = np.where((codes == ord("[")) | (codes == ord("{")), 1, -1)
    return max(int(np.cumsum(steps).max()), 0)


def check_json_depth(text: str, what: str = "request body") -> None:
    """MalformedBodyError (→ 422) when ``text`` nests deeper than MAX_JSON_DEPTH."""
    depth = json_nesting_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise MalformedBodyError(f"{what} nests arrays/objects {depth} deep; expected at most {MAX_JSON_DEPTH}")


def parse_json_text(text: str, what: str = "request body", expected: str = "a JSON object") -> Any:
    """``text`` parsed as JSON after the depth check; MalformedBodyError (→ 422) for anything the parser refuses
    (syntax, an integer beyond Python's digit limit, ...), naming ``expected``."""
    check_json_depth(text, what)
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as error:  # JSONDecodeError is a ValueError
        raise MalformedBodyError(f"{what} is not JSON ({str(error)[:200]}); expected {expected}") from None


class JSONBodyRoute(APIRoute):
    """An APIRoute whose body (if it takes one) must be JSON: 415 for another Content-Type, 422 for a body that is
    not UTF-8, not JSON or nested too deep, before FastAPI parses it (which would answer an undocumented 400 for
    some of these). The parsed body is left in the request's cache, so it is parsed once."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()
        if self.body_field is None:
            return handler

        async def checked_handler(request: Request) -> Response:
            require_json_content_type(request)
            raw = await request.body()
            if raw:
                text = decode_utf8(raw)
                check_json_depth(text)
                try:
                    await request.json()  # cached on the request: FastAPI's handler reads this
                except (ValueError, RecursionError) as error:
                    raise MalformedBodyError(f"request body is not JSON ({str(error)[:200]}); expected a JSON "
                                             f"object") from None
            return await handler(request)

        return checked_handler
