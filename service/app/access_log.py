"""uvicorn's access log written from a background thread: each request's line is formatted and written there, so the
response no longer waits for it (uvicorn logs a request as its response starts; formatting and writing the line
took about a tenth of the event loop's time per request at one client, py-spy on an open-scene /plan load)."""

from __future__ import annotations

import atexit
import logging
import queue
from logging.handlers import QueueHandler, QueueListener
from typing import TextIO


class QueuedStreamHandler(QueueHandler):
    """A ``logging.StreamHandler`` on ``stream`` whose records a ``QueueListener`` thread formats and writes, in
    order; the formatter set on this handler is the written one's. Records still queued at exit are written then."""

    def __init__(self, stream: TextIO | None = None) -> None:
        super().__init__(queue.SimpleQueue())
        self.target = logging.StreamHandler(stream)
        self.listener = QueueListener(self.queue, self.target)
        self.listener.start()
        atexit.register(self.stop)

    def setFormatter(self, fmt: logging.Formatter | None) -> None:
        self.target.setFormatter(fmt)

    def prepare(self, record: logging.LogRecord) -> logging.LogRecord:
        """The record as it is, formatted later by the listener's handler (QueueHandler would format it here, on
        the logging thread); uvicorn's access records carry plain values (address, method, path, status)."""
        return record

    def stop(self) -> None:
        """Write what is queued and stop the listener (idempotent)."""
        if self.listener._thread is not None:
            self.listener.stop()

    def close(self) -> None:
        self.stop()
        self.target.close()
        super().close()
