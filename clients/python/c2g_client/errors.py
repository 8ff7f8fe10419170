"""Errors the client raises: the server's status code and its ``detail`` message."""

from __future__ import annotations


class C2GAPIError(Exception):
    """A non-2xx answer (or a WebSocket ``error`` message): ``status_code`` and the server's ``detail``."""

    def __init__(self, status_code: int, detail: str) -> None:
        self.status_code, self.detail = status_code, detail
        super().__init__(f"{status_code}: {detail}")


class C2GBusyError(C2GAPIError):
    """503: every planning slot is busy (or the shared workspace store is unreachable); retry after
    ``retry_after_s`` seconds (the client already retried within its bounds)."""

    def __init__(self, status_code: int, detail: str, retry_after_s: float) -> None:
        super().__init__(status_code, detail)
        self.retry_after_s = retry_after_s
