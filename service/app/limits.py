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


class APIKeyMiddleware:
    """With a key set, every HTTP and WebSocket route outside OPEN_PATHS and OPEN_PREFIXES needs
    ``Authorization: Bearer <key>`` (compared in constant time); a WebSocket may instead offer the subprotocol
    ``c2g.bearer.<key>``. HTTP gets 401, a WebSocket handshake is refused (403)."""

    def __init__(self, app: ASGIApp, api_key: str) -> None:
        self.app = app
        self.expected = f"Bearer {api_key}".encode()
        self.expected_protocol = f"{WEBSOCKET_KEY_PROTOCOL}{api_key}".encode()

    def _authorised(self, scope: Scope) -> bool:
        given, protocols = b"", b""
        for name, value in scope.get("headers", ()):
            if name == b"authorization":
                given = value
            elif name == b"sec-websocket-protocol":
                protocols = value
        if hmac.compare_digest(given, self.expected):
            return True
        offered = [p.strip() for p in protocols.split(b",")] if scope["type"] == "websocket" else []
        return any(hmac.compare_digest(p, self.expected_protocol) for p in offered)

    @staticmethod
    def _open(path: str) -> bool:
        return path in OPEN_PATHS or path.startswith(OPEN_PREFIXES)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket") or self._open(scope["path"]) or self._authorised(scope):
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await receive()  # websocket.connect
            await send({"type": "websocket.close", "code": 1008, "reason": "missing or wrong API key"})
            return
        await _send_json(send, 401, "missing or wrong API key; expected the header 'Authorization: Bearer <key>'",
                         [(b"www-authenticate", b"Bearer")])
