"""The shared workspace store on Redis (``C2G_REDIS_URL``): workspace records by id, so that a workspace created on
one worker or replica can be planned in on any other, and beside each the roadmap's edge pass for it once a replica
has computed it (``roadmap_record``), under its own key with the same TTL.

Every call has bounded socket timeouts and at most one retry (a fresh connection after a Redis restart). After a
failure the store is taken as down for ``retry_after_s`` and calls fail at once (no Redis round trip) until then,
so an unreachable Redis never stalls plans; the next call after that tries again, so the service recovers by
itself. Writes are best effort: a workspace that cannot be stored stays in the worker's local cache.
"""

from __future__ import annotations

import enum
import logging
import threading
import time
from urllib.parse import urlsplit, urlunsplit

import redis
from redis.backoff import NoBackoff
from redis.retry import Retry

from service.app.workspace_record import CorruptRecordError, WorkspaceRecord, decode_record, encode_record
from service.errors import C2GError

logger = logging.getLogger(__name__)

KEY_PREFIX = "c2g:workspace:"
ROADMAP_KEY_PREFIX = "c2g:roadmap:"


class StoreUnavailableError(C2GError):
    """The shared store could not be asked (→ 503 with Retry-After)."""

    def __init__(self, message: str, retry_after_s: int) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s

    def __str__(self) -> str:
        return self.args[0]


class WriteResult(enum.StrEnum):
    STORED = "stored"
    TOO_LARGE = "too_large"
    UNAVAILABLE = "unavailable"


def redacted_url(url: str) -> str:
    """``url`` without its password (for messages, logs and /readyz)."""
    parts = urlsplit(url)
    if parts.password is None:
        return url
    netloc = f"{parts.username or ''}:***@{parts.hostname}" + (f":{parts.port}" if parts.port else "")
    return urlunsplit(parts._replace(netloc=netloc))


class WorkspaceStore:
    """Workspace records in Redis under ``c2g:workspace:<id>``, each with a TTL of ``ttl_s`` (renewed by ``touch``),
    at most ``max_record_bytes`` each (larger ones are not stored)."""

    def __init__(self, url: str, ttl_s: int, max_record_bytes: int, timeout_s: float, retry_after_s: int) -> None:
        self.url = redacted_url(url)
        self.name = f"the shared workspace store (Redis at {self.url})"
        self.ttl_s, self.max_record_bytes, self.retry_after_s = ttl_s, max_record_bytes, retry_after_s
        self._redis = redis.Redis.from_url(url, socket_timeout=timeout_s, socket_connect_timeout=timeout_s,
                                           retry=Retry(NoBackoff(), 1), health_check_interval=0)
        self._lock = threading.Lock()
        self._down_until = 0.0
        self._last_error: str | None = None
        self.recovered_s = float("-inf")
        """When (time.monotonic) Redis last answered after a failure: what it held may be gone."""

    @staticmethod
    def key(workspace_id: str) -> str:
        return KEY_PREFIX + workspace_id

    @staticmethod
    def roadmap_key(workspace_id: str) -> str:
        return ROADMAP_KEY_PREFIX + workspace_id

    def _call(self, what: str, method, *args):
        """``method(*args)`` on Redis; StoreUnavailableError at once while down, or when the call fails."""
        now = time.monotonic()
        if now < self._down_until:
            raise StoreUnavailableError(f"{self.name} is unreachable ({self._last_error}); retrying after "
                                        f"{self.retry_after_s} s", self.retry_after_s)
        try:
            result = method(*args)
        except redis.RedisError as error:
            with self._lock:
                if time.monotonic() >= self._down_until:
                    logger.warning("%s: %s failed: %s", self.name, what, error)
                self._down_until = time.monotonic() + self.retry_after_s
                self._last_error = f"{type(error).__name__}: {error}"
            raise StoreUnavailableError(f"{self.name} is unreachable ({self._last_error})",
                                        self.retry_after_s) from None
        if self._last_error is not None:
            with self._lock:
                if self._last_error is not None:
                    logger.warning("%s is reachable again", self.name)
                    self._last_error = None
                    self.recovered_s = time.monotonic()
        return result

    def get(self, workspace_id: str) -> WorkspaceRecord | None:
        """The record stored under ``workspace_id``, None when there is none; CorruptRecordError for bytes that are
        not a valid record for that id; StoreUnavailableError when Redis cannot be asked."""
        return self.get_with_roadmap(workspace_id)[0]

    def get_with_roadmap(self, workspace_id: str) -> tuple[WorkspaceRecord | None, bytes | None]:
        """``get``'s record and, in the same round trip, the roadmap record's bytes stored beside it (None when
        there are none; decoded by the caller, ``roadmap_record.decode_roadmap_record``)."""
        data, roadmap = self._call("MGET", self._redis.mget, [self.key(workspace_id), self.roadmap_key(workspace_id)])
        if data is None:
            return None, None
        return decode_record(data, workspace_id), roadmap

    def put(self, record: WorkspaceRecord) -> WriteResult:
        """Store ``record`` (replacing any under its id) with a fresh TTL; never raises."""
        data = encode_record(record)
        if len(data) > self.max_record_bytes:
            logger.info("workspace %s not shared: its record has %d bytes (C2G_STORE_MAX_RECORD_BYTES = %d)",
                        record.id, len(data), self.max_record_bytes)
            return WriteResult.TOO_LARGE
        try:
            self._call("SET", self._redis.set, self.key(record.id), data, self.ttl_s)
        except StoreUnavailableError:
            return WriteResult.UNAVAILABLE
        return WriteResult.STORED

    def get_roadmap(self, workspace_id: str) -> bytes | None:
        """The roadmap record's bytes stored beside workspace ``workspace_id`` (None: none); StoreUnavailableError
        when Redis cannot be asked."""
        return self._call("GET", self._redis.get, self.roadmap_key(workspace_id))

    def put_roadmap(self, workspace_id: str, data: bytes) -> WriteResult:
        """Store a roadmap record's bytes beside workspace ``workspace_id``'s record with a fresh TTL; never
        raises."""
        if len(data) > self.max_record_bytes:
            return WriteResult.TOO_LARGE
        try:
            self._call("SET", self._redis.set, self.roadmap_key(workspace_id), data, self.ttl_s)
        except StoreUnavailableError:
            return WriteResult.UNAVAILABLE
        return WriteResult.STORED

    def touch(self, workspace_id: str) -> bool | None:
        """Renew the TTL (of the roadmap record beside it too): True when the record is there, False when it is
        not, None when Redis cannot be asked."""
        def expire_both() -> list:
            pipeline = self._redis.pipeline(transaction=False)
            pipeline.expire(self.key(workspace_id), self.ttl_s)
            pipeline.expire(self.roadmap_key(workspace_id), self.ttl_s)
            return pipeline.execute()

        try:
            return bool(self._call("EXPIRE", expire_both)[0])
        except StoreUnavailableError:
            return None

    def delete(self, workspace_id: str) -> bool:
        """Drop the record (and the roadmap record beside it); True when there was a workspace record
        (StoreUnavailableError when Redis cannot be asked)."""
        def delete_both() -> list:
            pipeline = self._redis.pipeline(transaction=False)
            pipeline.delete(self.key(workspace_id))
            pipeline.delete(self.roadmap_key(workspace_id))
            return pipeline.execute()

        return bool(self._call("DEL", delete_both)[0])

    def state(self) -> tuple[bool, str | None]:
        """For /readyz: (whether a PING answered, the last error), without a round trip while down."""
        try:
            self._call("PING", self._redis.ping)
        except StoreUnavailableError:
            return False, self._last_error
        return True, None

    def close(self) -> None:
        self._redis.close()


__all__ = ["CorruptRecordError", "StoreUnavailableError", "WorkspaceStore", "WriteResult", "redacted_url"]
