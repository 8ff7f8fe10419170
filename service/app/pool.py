"""A bounded pool that runs plans and encodings off the event loop; beyond its size, ServiceBusyError (503)."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

from service.errors import C2GError

T = TypeVar("T")


class ServiceBusyError(C2GError):
    """Every planning slot is busy; retry after ``retry_after_s`` seconds."""

    def __init__(self, slots: int, retry_after_s: int) -> None:
        self.retry_after_s = retry_after_s
        super().__init__(f"all {slots} planning slots are busy (C2G_MAX_CONCURRENT_PLANS); retry after "
                         f"{retry_after_s} s")


class PlanSlot:
    """One admitted request's share of the pool: its jobs run one after another on the pool's threads.

    The slot is given back when the request is done with it and every job it started has finished (a job whose
    awaiting task was cancelled keeps the slot until its thread is done)."""

    def __init__(self, pool: PlanPool) -> None:
        self._pool = pool
        self._running = 0
        self._closed = False
        self._released = False
        self.handed_over = False
        """Set by a caller that passed the slot on to a task, which then closes it."""

    async def run(self, job: Callable[[], T]) -> T:
        """Run ``job`` in a pool thread and await its result."""
        future = self._pool._executor.submit(job)
        with self._pool._lock:
            self._running += 1
        future.add_done_callback(self._job_done)
        return await asyncio.wrap_future(future)

    def _job_done(self, _future=None) -> None:
        with self._pool._lock:
            self._running -= 1
        self._maybe_release()

    def close(self) -> None:
        """The request is done with the slot (given back once its jobs have finished); idempotent."""
        with self._pool._lock:
            self._closed = True
        self._maybe_release()

    def _maybe_release(self) -> None:
        with self._pool._lock:
            if self._closed and self._running == 0 and not self._released:
                self._released = True
                self._pool.in_flight -= 1
                self._pool._on_in_flight(self._pool.in_flight)


class PlanPool:
    """``slots`` worker threads; a request is admitted (``reserve``) only while fewer than ``slots`` are admitted.

    Admission comes first, before a request's body is read and parsed, so parsing large bodies is bounded by the
    same limit as planning (C2G_MAX_CONCURRENT_PLANS)."""

    def __init__(self, slots: int, retry_after_s: int, on_reject: Callable[[], None] | None = None,
                 on_in_flight: Callable[[int], None] | None = None) -> None:
        self.slots, self.retry_after_s = slots, retry_after_s
        self._on_reject = on_reject or (lambda: None)
        self._on_in_flight = on_in_flight or (lambda _count: None)
        self._executor = ThreadPoolExecutor(max_workers=slots, thread_name_prefix="c2g-plan")
        self._lock = threading.Lock()
        self.in_flight = 0

    def acquire(self) -> PlanSlot:
        """Admit one request (ServiceBusyError when every slot is taken); the caller closes the slot."""
        with self._lock:
            if self.in_flight >= self.slots:
                self._on_reject()
                raise ServiceBusyError(self.slots, self.retry_after_s)
            self.in_flight += 1
            self._on_in_flight(self.in_flight)
        return PlanSlot(self)

    @contextmanager
    def reserve(self) -> Iterator[PlanSlot]:
        """Admit one request (ServiceBusyError when every slot is taken) for the ``with`` block."""
        slot = self.acquire()
        try:
            yield slot
        finally:
            slot.close()

    async def run(self, job: Callable[[], T]) -> T:
        """Admit and run one ``job`` in a worker thread; ServiceBusyError when every slot is taken."""
        with self.reserve() as slot:
            return await slot.run(job)

    def shutdown(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)
