"""`deixis say TEXT`: publish a final transcript by hand, as a speech recogniser would.

No router or peer reachable within a second: one line and exit 1 (a put into nothing is lost).
Reachable but nobody subscribed after MATCH_WAIT_S: said, and published anyway.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time

from cli.args import fraction
from schemas import keys
from schemas.interaction import Transcript
from services.runtime.node import Node
from services.runtime.session import unreachable, wait_linked
from settings import Settings

#: How long to wait for a subscriber (the orchestrator, a strategy) before publishing anyway.
MATCH_WAIT_S = 3.0


async def _say(settings: Settings, args: argparse.Namespace) -> int:
    node = Node("say", settings, announce=False)
    try:
        if not await wait_linked(node.session):
            print(f"deixis say: {unreachable(settings.zenoh)}", file=sys.stderr, flush=True)
            return 1
        pub = node.publisher(keys.transcript(settings.cell), block=True)
        deadline = time.monotonic() + MATCH_WAIT_S
        while not pub.has_subscribers() and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        if not pub.has_subscribers():
            print(f"deixis say: nobody listens on {pub.key}; publishing anyway", file=sys.stderr)
        await asyncio.sleep(0.2)  # let the routes to every subscriber settle
        msg = Transcript(
            text=args.text,
            is_final=not args.partial,
            confidence=args.confidence,
            language=args.language,
            source="cli",
            stamp=time.time(),
        )
        pub.put(msg)
        await asyncio.sleep(0.3)  # flush before the session closes
        print(f"deixis say: {args.text!r} on {pub.key}", file=sys.stderr)
        return 0
    finally:
        await node.close()


def run_say(settings: Settings, args: argparse.Namespace) -> int:
    return asyncio.run(_say(settings, args))


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("text")
    p.add_argument("--language", default="en", help="language code (default en)")
    p.add_argument("--confidence", type=fraction, default=1.0, help="0 to 1 (default 1)")
    p.add_argument("--partial", action="store_true", help="not final (selects nothing)")


run = run_say
