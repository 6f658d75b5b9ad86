"""`deixis echo KEYEXPR`: decoded messages as JSON lines, joining the local network with no flags.

Nothing reachable is said on stderr within LINK_WAIT_S, and echo keeps waiting (a router or
`deixis up` may start later); it says so again when the network answers. Exit 0, or 1 when
nothing was ever reachable, or 2 for a key expression Zenoh refuses.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys

import zenoh

from cli.args import count_or_zero, positive
from schemas.jsonview import dumps, sample_to_json
from services.runtime.node import Node
from services.runtime.session import is_linked, unreachable, wait_linked, zenoh_reason
from settings import Settings


def check_keyexpr(text: str) -> str | None:
    """Why Zenoh refuses `text` as a key expression, or None when it takes it."""
    try:
        zenoh.KeyExpr(text)
    except zenoh.ZError as exc:
        reason = zenoh_reason(exc)
        return reason.split("`: ", 1)[1] if reason.startswith("Invalid Key Expr `") else reason
    return None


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

    said = False

    def say_unreachable() -> None:
        nonlocal said
        said = True
        print(
            f"deixis echo: {unreachable(settings.zenoh)}; waiting for one (Ctrl-C stops)",
            file=sys.stderr,
            flush=True,
        )

    async def watch_link() -> None:
        """Say at once when nothing answers, and again when something does."""
        if await wait_linked(node.session):
            return
        say_unreachable()
        while not is_linked(node.session):
            await asyncio.sleep(0.2)
        print(f"deixis echo: joined the Zenoh network; echoing {keyexpr}", file=sys.stderr)

    task = asyncio.create_task(pump())
    link = asyncio.create_task(watch_link())
    await stop.wait()
    linked = link.done() or is_linked(node.session)
    if not linked and not said:  # stopped (--seconds) before the link wait was over
        say_unreachable()
    for t in (task, link):
        t.cancel()
    await asyncio.gather(task, link, return_exceptions=True)
    await node.close()
    return 0 if linked or printed else 1


def run_echo(settings: Settings, args: argparse.Namespace) -> int:
    refused = check_keyexpr(args.keyexpr)
    if refused is not None:
        print(
            f"deixis echo: {args.keyexpr!r} is not a Zenoh key expression: {refused} "
            "(e.g. 'deixis/demo/**' or 'deixis/*/status/*')",
            file=sys.stderr,
        )
        return 2
    try:
        return asyncio.run(_echo(settings, args.keyexpr, args.count, args.seconds, args.full))
    except BrokenPipeError:
        sys.stderr.close()
        return 0


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("keyexpr", help="Zenoh key expression, e.g. 'deixis/demo/**'")
    p.add_argument("--count", type=count_or_zero, default=0, help="stop after N messages")
    p.add_argument("--seconds", type=positive, default=None, help="stop after this long")
    p.add_argument("--full", action="store_true", help="print binary fields in base64")


run = run_echo
