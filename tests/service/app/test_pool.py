"""PlanPool: jobs run on lanes (or, after waiting, extra threads), at most ``slots`` at once; beyond that
ServiceBusyError (503)."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from service.app.pool import PlanPool, ServiceBusyError, available_cores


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


def test_lanes_default_to_the_available_cores_and_never_exceed_the_slots() -> None:
    assert PlanPool(64, retry_after_s=1).threads == min(64, available_cores())
    assert PlanPool(1, retry_after_s=1).threads == 1
    assert PlanPool(8, retry_after_s=1, threads=3).threads == 3
    assert available_cores() >= 1


def test_jobs_queue_on_the_lanes_while_one_is_free_soon() -> None:
    pool = PlanPool(3, retry_after_s=1, threads=1, spill_after_s=5.0)

    async def scenario():
        return await asyncio.gather(*(pool.run(lambda: threading.current_thread().name) for _ in range(3)))

    names = asyncio.run(scenario())
    assert len(set(names)) == 1 and names[0].startswith("c2g-plan_")  # one lane ran all three, one after another
    assert pool.spilled == 0
    pool.shutdown()


def test_a_job_that_waits_too_long_for_a_lane_starts_on_an_extra_thread() -> None:
    spills = []
    pool = PlanPool(2, retry_after_s=1, threads=1, spill_after_s=0.05, on_spill=lambda: spills.append(1))
    release = threading.Event()

    async def scenario():
        held = asyncio.ensure_future(pool.run(lambda: release.wait(10)))  # a long plan holds the only lane
        await asyncio.sleep(0.02)
        began = time.perf_counter()
        name = await pool.run(lambda: threading.current_thread().name)
        waited = time.perf_counter() - began
        assert not held.done()  # the short job did not wait for the long one
        release.set()
        assert await held is True
        return name, waited

    name, waited = asyncio.run(scenario())
    assert name.startswith("c2g-plan-extra")
    assert 0.04 <= waited < 2.0
    assert pool.spilled == 1 and spills == [1] and pool.in_flight == 0
    pool.shutdown()


def test_a_spilled_job_raises_its_error_and_frees_its_slot() -> None:
    pool = PlanPool(2, retry_after_s=1, threads=1, spill_after_s=0.02)
    release = threading.Event()

    def broken():
        raise ValueError("inside the spilled job")

    async def scenario():
        held = asyncio.ensure_future(pool.run(lambda: release.wait(10)))
        await asyncio.sleep(0.02)
        with pytest.raises(ValueError, match="inside the spilled job"):
            await pool.run(broken)
        release.set()
        await held
        assert pool.in_flight == 0

    asyncio.run(scenario())
    assert pool.spilled == 1
    pool.shutdown()


def test_a_cancelled_request_drops_its_queued_job_and_frees_its_slot() -> None:
    pool = PlanPool(2, retry_after_s=1, threads=1, spill_after_s=5.0)
    release, ran = threading.Event(), []

    async def scenario():
        with pool.reserve() as holder:
            blocker = asyncio.ensure_future(holder.run(lambda: release.wait(10)))
            await asyncio.sleep(0.02)
            with pool.reserve() as waiter:  # queued behind the blocker on the only lane
                queued = asyncio.ensure_future(waiter.run(lambda: ran.append(1)))
                await asyncio.sleep(0.05)
                queued.cancel()
                with pytest.raises(asyncio.CancelledError):
                    await queued
            assert pool.in_flight == 1  # the waiter's slot is free at once: its job never started
            release.set()
            await blocker
        await asyncio.sleep(0.05)  # the blocker's lane is free: a dropped job would run now

    asyncio.run(scenario())
    assert ran == [] and pool.in_flight == 0 and pool.spilled == 0
    pool.shutdown()
