"""`deixis echo KEYEXPR`: decoded messages as JSON lines, joining the local network with no flags."""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys

from schemas.jsonview import dumps, sample_to_json
from services.runtime.node import Node
from settings import Settings


async def _echo(
    settings: Settings, keyexpr: str, count: int, seconds: float | None, full: bool
) -> int:
    node = Node("echo", settings, announce=False)
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    if seconds is not None:
        loop.call_later(seconds, stop.set)
    printed = 0
    sub = node.subscribe_raw(keyexpr)

    async def pump() -> None:
        nonlocal printed
        async for raw in sub:
            print(dumps(sample_to_json(raw.key, raw.payload, raw.encoding, full)), flush=True)
            printed += 1
            if count and printed >= count:
                stop.set()
                return

    task = asyncio.create_task(pump())
    await stop.wait()
    task.cancel()
    await asyncio.gather(task, return_exceptions=True)
    await node.close()
    return 0


def run_echo(settings: Settings, args: argparse.Namespace) -> int:
    try:
        return asyncio.run(_echo(settings, args.keyexpr, args.count, args.seconds, args.full))
    except BrokenPipeError:
        sys.stderr.close()
        return 0


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("keyexpr")
    p.add_argument("--count", type=int, default=0, help="stop after N messages")
    p.add_argument("--seconds", type=float, default=None, help="stop after this long")
    p.add_argument("--full", action="store_true", help="print binary fields in base64")


run = run_echo
