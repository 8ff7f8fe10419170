"""Request body size limit (413) and the optional API key (401), as ASGI middleware in front of the routes."""

from __future__ import annotations

import hmac
import json

from starlette.types import ASGIApp, Message, Receive, Scope, Send

OPEN_PATHS = frozenset({"/healthz", "/readyz", "/", "/viewer"})
"""Routes that answer without the API key: health probes and the viewer page (which asks for the key)."""
OPEN_PREFIXES = ("/viewer/static/",)
"""Static files of the viewer: HTML, JavaScript and three.js, no data."""
WEBSOCKET_KEY_PROTOCOL = "c2g.bearer."
"""Browsers cannot set headers on a WebSocket: they may offer the subprotocol ``c2g.bearer.<key>`` instead."""


async def _send_json(send: Send, status: int, detail: str, headers: list[tuple[bytes, bytes]] = ()) -> None:
    body = json.dumps({"detail": detail}, separators=(",", ":"), ensure_ascii=False).encode()  # as JSONResponse
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            *headers]})
    await send({"type": "http.response.body", "body": body})


class BodySizeLimitMiddleware:
    """413 for HTTP bodies over ``max_bytes``: by Content-Length up front, else counted while streaming."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        detail = f"request body exceeds {self.max_bytes} bytes (C2G_MAX_BODY_BYTES)"
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    too_large = int(value) > self.max_bytes
                except ValueError:
                    too_large = False
                if too_large:
                    await _send_json(send, 413, detail)
                    return
        received = 0
        started = answered = False

        async def counted_receive() -> Message:
            nonlocal received, answered
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:  # answer 413 now; the app sees a disconnect, its reply is dropped
                    if not started and not answered:
                        answered = True
                        await _send_json(send, 413, detail)
                    return {"type": "http.disconnect"}
            return message

        async def tracked_send(message: Message) -> None:
            nonlocal started
            if answered:
                return
            started = started or message["type"] == "http.response.start"
            await send(message)

        await self.app(scope, counted_receive, tracked_send)


AUTH_PROTOCOL_SCOPE_KEY = "c2g.auth_protocol"
"""Where APIKeyMiddleware leaves the offered subprotocol that carried the key: the one to select on accept."""


class APIKeyMiddleware:
    """With a key set, every HTTP and WebSocket route outside OPEN_PATHS and OPEN_PREFIXES needs exactly one
    ``Authorization: Bearer <key>`` header (scheme case-insensitive, key compared in constant time); a WebSocket
    may instead offer the subprotocol ``c2g.bearer.<key>`` among others: the matching one is left in
    ``scope[AUTH_PROTOCOL_SCOPE_KEY]`` for the route to select (a wrong key is never echoed). HTTP gets 401, a
    WebSocket handshake is refused (403)."""

    def __init__(self, app: ASGIApp, api_key: str) -> None:
        self.app = app
        self.expected = api_key.encode()
        self.expected_protocol = f"{WEBSOCKET_KEY_PROTOCOL}{api_key}".encode()

    def _bearer_matches(self, value: bytes) -> bool:
        scheme, _, token = value.strip().partition(b" ")
        return scheme.lower() == b"bearer" and hmac.compare_digest(token.strip(), self.expected)

    def _refusal(self, scope: Scope) -> str | None:
        """None when the request may pass (an offered key protocol is then noted in the scope), else why not."""
        given = [value for name, value in scope.get("headers", ()) if name == b"authorization"]
        if len(given) > 1:
            return (f"{len(given)} Authorization headers; expected exactly one header "
                    f"'Authorization: Bearer <key>'")
        if given and self._bearer_matches(given[0]):
            return None
        if scope["type"] == "websocket":
            offered = [p.strip() for name, value in scope.get("headers", ()) if name == b"sec-websocket-protocol"
                       for p in value.split(b",")]
            matching = [p for p in offered if hmac.compare_digest(p, self.expected_protocol)]
            if matching:
                scope[AUTH_PROTOCOL_SCOPE_KEY] = matching[0].decode("latin-1")
                return None
        return "missing or wrong API key; expected the header 'Authorization: Bearer <key>'"

    @staticmethod
    def _open(path: str) -> bool:
        return path in OPEN_PATHS or path.startswith(OPEN_PREFIXES)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket") or self._open(scope["path"]):
            await self.app(scope, receive, send)
            return
        refusal = self._refusal(scope)
        if refusal is None:
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await receive()  # websocket.connect
            await send({"type": "websocket.close", "code": 1008, "reason": refusal[:120]})
            return
        await _send_json(send, 401, refusal, [(b"www-authenticate", b"Bearer")])
