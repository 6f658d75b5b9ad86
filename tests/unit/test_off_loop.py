"""Slow start-up work runs off the loop: its result or error comes back, and a cancel (a stop
signal) does not wait for it."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from services.runtime.bridge import off_loop


def test_result_and_error_come_back_to_the_loop() -> None:
    async def go() -> tuple[int, str]:
        loop_thread = threading.get_ident()
        value = await off_loop(lambda a, b: a + b, 2, 3)
        worker = await off_loop(threading.get_ident)
        assert worker != loop_thread
        return value, "ok"

    assert asyncio.run(go()) == (5, "ok")

    def boom() -> None:
        raise ValueError("no camera")

    with pytest.raises(ValueError, match="no camera"):
        asyncio.run(off_loop(boom))


def test_a_cancel_does_not_wait_for_the_work() -> None:
    release = threading.Event()

    async def go() -> float:
        task = asyncio.create_task(off_loop(release.wait, 30.0))
        await asyncio.sleep(0.05)
        t0 = time.monotonic()
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
        return time.monotonic() - t0

    try:
        t0 = time.monotonic()
        cancelled_in = asyncio.run(go())
        assert cancelled_in < 1.0
        assert time.monotonic() - t0 < 5.0  # asyncio.run did not join the worker either
    finally:
        release.set()
