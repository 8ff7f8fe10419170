"""A bounded pool that runs plans and encodings off the event loop; beyond its size, ServiceBusyError (503)."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

from service.errors import C2GError

T = TypeVar("T")


class ServiceBusyError(C2GError):
    """Every planning slot is busy; retry after ``retry_after_s`` seconds."""

    def __init__(self, slots: int, retry_after_s: int) -> None:
        self.retry_after_s = retry_after_s
        super().__init__(f"all {slots} planning slots are busy (C2G_MAX_CONCURRENT_PLANS); retry after "
                         f"{retry_after_s} s")


class PlanPool:
    """``slots`` worker threads; ``run`` admits a job only while fewer than ``slots`` are running or queued."""

    def __init__(self, slots: int, retry_after_s: int, on_reject: Callable[[], None] | None = None) -> None:
        self.slots, self.retry_after_s = slots, retry_after_s
        self._on_reject = on_reject or (lambda: None)
        self._executor = ThreadPoolExecutor(max_workers=slots, thread_name_prefix="c2g-plan")
        self._lock = threading.Lock()
        self.in_flight = 0

    def _admit(self) -> None:
        with self._lock:
            if self.in_flight >= self.slots:
                self._on_reject()
                raise ServiceBusyError(self.slots, self.retry_after_s)
            self.in_flight += 1

    def _release(self, _future=None) -> None:
        with self._lock:
            self.in_flight -= 1

    async def run(self, job: Callable[[], T]) -> T:
        """Run ``job`` in a worker thread and await its result; ServiceBusyError when every slot is taken.

        If the awaiting task is cancelled the job still finishes in its thread (holding its slot until then).
        """
        self._admit()
        try:
            future = self._executor.submit(job)
        except BaseException:
            self._release()
            raise
        future.add_done_callback(self._release)
        return await asyncio.wrap_future(future)

    def shutdown(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)
