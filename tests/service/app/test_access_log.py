"""The access log's queued handler: every record is written, in order, formatted on the listener's thread (not the
caller's), and what is still queued when it stops is written; ``c2g-serve``'s logging set-up uses it for
uvicorn's access log only."""

from __future__ import annotations

import io
import logging
import logging.config
import threading

from service.app.access_log import QueuedStreamHandler
from service.app.cli import log_config


class _ThreadNamingFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return f"{threading.get_ident()} {super().format(record)}"


def test_records_are_written_in_order_from_another_thread() -> None:
    stream = io.StringIO()
    handler = QueuedStreamHandler(stream)
    handler.setFormatter(_ThreadNamingFormatter("%(message)s"))
    logger = logging.getLogger("tests.access_log.order")
    logger.addHandler(handler)
    logger.propagate, logger.level = False, logging.INFO
    try:
        for k in range(500):
            logger.info("request %d from %s", k, "127.0.0.1:5000")
    finally:
        handler.close()  # writes what is still queued
        logger.removeHandler(handler)
    lines = stream.getvalue().splitlines()
    assert [line.split(" ", 1)[1] for line in lines] == [f"request {k} from 127.0.0.1:5000" for k in range(500)]
    assert str(threading.get_ident()) not in {line.split(" ", 1)[0] for line in lines}
    handler.close()  # a second close does nothing


def test_serve_logging_queues_the_access_log_only() -> None:
    config = log_config("info")
    assert config["handlers"]["access"]["()"] == "service.app.access_log.QueuedStreamHandler"
    assert config["handlers"]["default"]["class"] == "logging.StreamHandler"
    assert config["handlers"]["access"]["formatter"] == "access"
