"""Hand freed heap pages back to the OS, on glibc: after an oversized payload, and now and then.

Zenoh reassembles a large payload on its own threads, in buffers of glibc's per-thread arenas;
once it is dropped, the pages stay in the arena (counted in RSS) until something trims them. A
flood of 30 MB payloads would otherwise leave each receiving service tens of MB larger. Frames
do the same in small: a service that makes and drops megabyte buffers 30 times a second on
several threads leaves freed frame-sized holes in its arenas, and its RSS climbs in frame-sized
steps towards a high-water mark that takes an hour to reach (the camera: +7.4 MB in 38 minutes
of a soak, flat after). A trim every PERIOD_S hands those pages back, so RSS follows what is in
use. Elsewhere (musl, macOS) there is no `malloc_trim` and this does nothing.
"""

from __future__ import annotations

import asyncio
import ctypes
import ctypes.util
import logging
from collections.abc import Callable

log = logging.getLogger(__name__)


def _malloc_trim() -> Callable[[], None] | None:
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        trim = libc.malloc_trim
    except (OSError, AttributeError, TypeError):
        return None
    trim.argtypes = [ctypes.c_size_t]
    trim.restype = ctypes.c_int

    def run() -> None:
        trim(0)  # 0: keep no padding at the top of the main heap; every arena is trimmed

    return run


_TRIM = _malloc_trim()
#: A service's periodic trim: a few milliseconds of the loop once a minute.
PERIOD_S = 60.0


class Trimmer:
    """`soon()` asks for one trim `delay_s` later; more asks meanwhile join it (a flood trims
    once per delay, after Zenoh has let go of the payloads)."""

    def __init__(self, loop: asyncio.AbstractEventLoop, delay_s: float = 0.5) -> None:
        self._loop = loop
        self._delay_s = delay_s
        self._pending: asyncio.TimerHandle | None = None
        self._periodic: asyncio.TimerHandle | None = None
        self.trims = 0

    def soon(self) -> None:
        if _TRIM is None or self._pending is not None:
            return
        self._pending = self._loop.call_later(self._delay_s, self._run)

    def _run(self) -> None:
        self._pending = None
        if _TRIM is not None:
            _TRIM()
            self.trims += 1

    def every(self, period_s: float = PERIOD_S) -> None:
        """Trim every `period_s` from now on, until `cancel()`."""
        if _TRIM is None:
            return

        def tick() -> None:
            self._run()
            self._periodic = self._loop.call_later(period_s, tick)

        self._periodic = self._loop.call_later(period_s, tick)

    def cancel(self) -> None:
        for handle in (self._pending, self._periodic):
            if handle is not None:
                handle.cancel()
        self._pending = self._periodic = None
