"""Large payloads written once into Zenoh shared memory: the put then moves no bytes.

`put(bytes)` costs zenoh-python two copies of a frame: into a `ZBytes`, then (transport shared
memory on, the default) into the transport's shared-memory buffer. Writing the payload into a
buffer of our own provider costs one, and local subscribers read it where it is; remote peers
get it serialized by Zenoh as usual. Whenever the provider cannot help (shared memory off, a
small payload, the pool still held by slow readers, the unstable API missing) the plain bytes
go out instead: the wire is the same either way.
"""

from __future__ import annotations

import logging
import threading

import zenoh

log = logging.getLogger(__name__)

#: Payloads from this size on go through shared memory (a Frame is 1.5 MB, commands < 1 kB).
MIN_BYTES = 256 * 1024
#: The pool holds this many payloads of the first size seen, and at least POOL_MIN_BYTES.
POOL_PAYLOADS = 8
POOL_MIN_BYTES = 16 * 1024 * 1024


class ShmWriter:
    """One shared-memory provider per node, made on the first large payload; thread-safe."""

    def __init__(
        self, enabled: bool, min_bytes: int = MIN_BYTES, pool_bytes: int | None = None
    ) -> None:
        """`pool_bytes`: the pool's size; by default sized from the first large payload."""
        self.enabled = enabled
        self.min_bytes = min_bytes
        self._pool_request = pool_bytes
        self.written = 0
        self.fallbacks = 0  # large payloads sent as bytes: the pool was full
        self._provider: zenoh.shm.ShmProvider | None = None
        self._pool_bytes = 0
        self._lock = threading.Lock()

    def payload(self, data: bytes) -> bytes | zenoh.shm.ZShmMut:
        """What to put: a shared-memory buffer holding `data`, or `data` itself."""
        if not self.enabled or len(data) < self.min_bytes:
            return data
        provider = self._provider or self._make(len(data))
        if provider is None or len(data) > self._pool_bytes:
            return data
        try:
            buf = provider.alloc(len(data), policy=zenoh.shm.GarbageCollect())
        except zenoh.ZError:  # every chunk is still held by readers: they get bytes this time
            self.fallbacks += 1
            return data
        buf[:] = data
        self.written += 1
        return buf

    def _make(self, size: int) -> zenoh.shm.ShmProvider | None:
        with self._lock:
            if self._provider is None and self.enabled:
                pool = self._pool_request or max(POOL_MIN_BYTES, POOL_PAYLOADS * size)
                try:
                    self._provider = zenoh.shm.ShmProvider.default_backend(pool)
                    self._pool_bytes = pool
                except Exception as exc:  # no /dev/shm, or the API changed: plain bytes then
                    log.info("zenoh shared memory unavailable, payloads go as bytes: %s", exc)
                    self.enabled = False
            return self._provider
