"""PlanPool: jobs run in worker threads, at most ``slots`` at once; beyond that ServiceBusyError (503)."""

from __future__ import annotations

import asyncio
import threading

import pytest

from service.app.pool import PlanPool, ServiceBusyError


def test_jobs_run_off_the_event_loop_and_slots_are_released() -> None:
    pool = PlanPool(2, retry_after_s=3)

    async def scenario():
        loop_thread = threading.get_ident()
        thread = await pool.run(threading.get_ident)
        assert thread != loop_thread
        assert pool.in_flight == 0
        return await asyncio.gather(*(pool.run(lambda k=k: k * k) for k in range(2)))

    assert asyncio.run(scenario()) == [0, 1]
    pool.shutdown()


def test_beyond_the_slots_jobs_are_refused_with_retry_after() -> None:
    rejected = []
    pool = PlanPool(1, retry_after_s=3, on_reject=lambda: rejected.append(1))
    release = threading.Event()

    async def scenario():
        held = asyncio.ensure_future(pool.run(release.wait))
        await asyncio.sleep(0.05)
        with pytest.raises(ServiceBusyError, match="all 1 planning slots are busy") as busy:
            await pool.run(lambda: None)
        assert busy.value.retry_after_s == 3
        release.set()
        await held
        assert await pool.run(lambda: "again") == "again"

    asyncio.run(scenario())
    assert rejected == [1]
    pool.shutdown()


def test_errors_propagate_and_free_the_slot() -> None:
    pool = PlanPool(1, retry_after_s=1)

    def broken():
        raise ValueError("inside the job")

    async def scenario():
        with pytest.raises(ValueError, match="inside the job"):
            await pool.run(broken)
        assert pool.in_flight == 0

    asyncio.run(scenario())
    pool.shutdown()
