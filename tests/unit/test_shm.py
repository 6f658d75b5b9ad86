"""Large payloads into Zenoh shared memory, and plain bytes whenever that cannot be done."""

from __future__ import annotations

import os

import zenoh

from services.runtime.shm import ShmWriter


def test_a_large_payload_is_copied_into_shared_memory() -> None:
    writer = ShmWriter(True, min_bytes=1024)
    data = os.urandom(300_000)
    buf = writer.payload(data)
    assert isinstance(buf, zenoh.shm.ZShmMut) and bytes(buf) == data
    sent = zenoh.ZBytes(buf)  # what put does with it: no copy, still shared memory
    assert sent.as_shm() is not None and sent.to_bytes() == data
    assert writer.written == 1 and writer.fallbacks == 0


def test_small_payloads_and_a_disabled_writer_give_the_bytes_back() -> None:
    data = os.urandom(2048)
    assert ShmWriter(True, min_bytes=4096).payload(data) is data
    assert ShmWriter(False, min_bytes=1).payload(data) is data


def test_a_full_pool_falls_back_to_bytes_and_recovers() -> None:
    writer = ShmWriter(True, min_bytes=1024, pool_bytes=1 << 20)
    data = os.urandom(400_000)
    held = [writer.payload(data), writer.payload(data)]  # readers still hold both
    assert all(isinstance(b, zenoh.shm.ZShmMut) for b in held)
    assert writer.payload(data) is data and writer.fallbacks == 1
    big = os.urandom(2 << 20)
    assert writer.payload(big) is big  # larger than the whole pool: bytes
    held.clear()  # the readers let go: the chunks are collected on the next allocation
    again = writer.payload(data)
    assert isinstance(again, zenoh.shm.ZShmMut) and bytes(again) == data
