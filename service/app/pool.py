"""A bounded pool that runs plans and encodings off the event loop; beyond its size, ServiceBusyError (503).

Admitted jobs run on a few *lanes*, one thread per CPU the process may use by default: more Python threads than
cores only pass the GIL back and forth (measured in docs/planner.md). So that a long plan cannot hold up the jobs
queued behind it, a job that has waited ``spill_after_s`` for a lane starts on an extra thread instead (at most
``slots`` jobs run at once, as before).
"""

from __future__ import annotations

import asyncio
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

from service.errors import C2GError

T = TypeVar("T")

SPILL_AFTER_S = 0.02
"""How long an admitted job waits for a lane before it starts on an extra thread (s)."""


def available_cores() -> int:
    """The CPUs this process may run on (its affinity mask; the machine's count where there is none), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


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
        """Run ``job`` on a lane (or, after waiting ``spill_after_s`` for one, an extra thread) and await its result.
        Cancelling the await drops the job if it has not started."""
        pool, loop = self._pool, asyncio.get_running_loop()
        outcome = loop.create_future()
        with pool._lock:
            self._running += 1
            queued = pool._lane_jobs >= pool.threads
            pool._lane_jobs += 1
        spilled = False

        def job_finished(future: Future) -> None:  # in the job's thread, or wherever it was cancelled
            self._job_done()  # first: the slot is free by the time the request resumes
            if not future.cancelled() and not loop.is_closed():
                loop.call_soon_threadsafe(_settle, outcome, future)

        def lane_finished(future: Future) -> None:
            with pool._lock:
                pool._lane_jobs -= 1
            if not (spilled and future.cancelled()):  # a spilled job finishes on its extra thread
                job_finished(future)

        def spill() -> None:
            nonlocal spilled, current
            if outcome.done():  # the request was cancelled meanwhile
                return
            spilled = True
            if not current.cancel():  # it has started on a lane after all
                spilled = False
                return
            pool.spilled += 1
            pool._on_spill()
            current = pool._extra.submit(job)
            current.add_done_callback(job_finished)

        current = pool._lanes.submit(job)
        current.add_done_callback(lane_finished)
        timer = loop.call_later(pool.spill_after_s, spill) if queued and pool._extra is not None else None
        try:
            return await outcome
        except asyncio.CancelledError:
            current.cancel()
            raise
        finally:
            if timer is not None:
                timer.cancel()

    def _job_done(self) -> None:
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
    """A request is admitted (``reserve``) only while fewer than ``slots`` are admitted; its jobs run on ``threads``
    lanes (default: one per available CPU, at most ``slots``), or on one of ``slots - threads`` extra threads once a
    job has waited ``spill_after_s`` for a lane.

    Admission comes first, before a request's body is read and parsed, so parsing large bodies is bounded by the
    same limit as planning (C2G_MAX_CONCURRENT_PLANS)."""

    def __init__(self, slots: int, retry_after_s: int, on_reject: Callable[[], None] | None = None,
                 on_in_flight: Callable[[int], None] | None = None, threads: int | None = None,
                 spill_after_s: float = SPILL_AFTER_S, on_spill: Callable[[], None] | None = None) -> None:
        self.slots, self.retry_after_s = slots, retry_after_s
        self.threads = min(slots, threads or available_cores())
        self.spill_after_s = spill_after_s
        self._on_reject = on_reject or (lambda: None)
        self._on_in_flight = on_in_flight or (lambda _count: None)
        self._on_spill = on_spill or (lambda: None)
        self._lanes = ThreadPoolExecutor(max_workers=self.threads, thread_name_prefix="c2g-plan")
        self._extra = (ThreadPoolExecutor(max_workers=slots - self.threads, thread_name_prefix="c2g-plan-extra")
                       if slots > self.threads else None)
        self._lock = threading.Lock()
        self._lane_jobs = 0
        """Jobs given to the lanes that have neither finished nor moved to an extra thread."""
        self.in_flight = 0
        self.spilled = 0
        """Jobs that started on an extra thread because every lane was busy for ``spill_after_s``."""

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
        for executor in (self._lanes, self._extra):
            if executor is not None:
                executor.shutdown(wait=False, cancel_futures=True)


def _settle(outcome: asyncio.Future, future: Future) -> None:
    """Give ``outcome`` (on the event loop) the finished job's result or exception, unless it was cancelled."""
    if outcome.cancelled():
        return
    error = future.exception()
    if error is None:
        outcome.set_result(future.result())
    else:
        outcome.set_exception(error)
