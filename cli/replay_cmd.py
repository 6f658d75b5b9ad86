"""`deixis replay FILE.mcap`: every recorded sample back on its key, paced by its log time.

Exit 0 at the end (or on Ctrl-C), 1 when the file turns out truncated or corrupt part-way (the
samples before the bad record were replayed; the message names the file and the byte offset),
2 for bad arguments (no such file, not an MCAP file, a bad --speed or --keys).
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
import threading
from pathlib import Path

from cli.echo import check_keyexpr
from cli.view_extra import missing_view
from settings import Settings

MCAP_MAGIC = b"\x89MCAP0\r\n"
#: After the publishers are declared, time for the routers to match them with subscribers.
SETTLE_S = 0.3


def speed(text: str) -> float | None:
    """`max` (None: as fast as possible) or a positive factor of the recorded pace."""
    if text.strip().lower() == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is neither a number nor 'max' (e.g. 1.0, 0.5, 2, max)"
        ) from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive factor or 'max', got {text}")
    return value


def bad_file(path: Path) -> str | None:
    """Why `path` cannot be replayed at all, else None (later damage is found while reading)."""
    if not path.is_file():
        return f"{path}: no such file" if not path.exists() else f"{path} is not a file"
    try:
        with path.open("rb") as f:
            head = f.read(len(MCAP_MAGIC))
    except OSError as exc:
        return f"cannot read {path}: {exc.strerror or exc}"
    if head != MCAP_MAGIC:
        return f"{path} is not an MCAP file (its first bytes are not MCAP's magic)"
    return None


async def _replay(settings: Settings, args: argparse.Namespace, path: Path) -> int:
    from services.recorder.replay import Replayer, ReplayOptions
    from services.runtime.node import Node
    from services.runtime.session import unreachable, wait_linked

    node = Node("replay", settings, announce=False)
    stop = threading.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    if not await wait_linked(node.session):
        print(f"deixis replay: {unreachable(settings.zenoh)}", file=sys.stderr)
    options = ReplayOptions(
        speed=args.speed, keys=tuple(args.keys), loop=args.loop, restamp=args.restamp
    )
    replayer = Replayer(node, path, options)
    await asyncio.to_thread(replayer.prepare)
    await asyncio.sleep(SETTLE_S)
    pace = "as fast as possible" if args.speed is None else f"at {args.speed:g}x"
    print(
        f"deixis replay: {path} {pace}"
        + (f", keys {' '.join(args.keys)}" if args.keys else "")
        + (", looping" if args.loop else "")
        + (", restamped to now" if args.restamp else ""),
        file=sys.stderr,
        flush=True,
    )
    report = await asyncio.to_thread(replayer.run, stop)
    await node.close()
    print(
        f"deixis replay: {report.published} samples published, {report.skipped} filtered out, "
        f"{report.passes} pass(es), at most {report.late_max_ms:.1f} ms behind schedule",
        file=sys.stderr,
        flush=True,
    )
    if report.error is not None:
        print(
            f"deixis replay: stopped: {report.error}; the {report.published} samples before it "
            "were replayed",
            file=sys.stderr,
        )
        return 1
    return 0


def run(settings: Settings, args: argparse.Namespace) -> int:
    if missing_view("deixis replay"):
        return 2
    path = Path(args.file)
    wrong = bad_file(path)
    for keyexpr in args.keys:
        refused = check_keyexpr(keyexpr)
        if wrong is None and refused is not None:
            wrong = f"--keys {keyexpr!r} is not a Zenoh key expression: {refused}"
    if wrong is not None:
        print(f"deixis replay: {wrong}", file=sys.stderr)
        return 2
    return asyncio.run(_replay(settings, args, path))


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE.mcap", help="a recording of `deixis record`")
    p.add_argument(
        "--speed",
        type=speed,
        default=1.0,
        metavar="FACTOR|max",
        help="pace relative to the recording (default 1.0), or max: as fast as possible",
    )
    p.add_argument(
        "--keys",
        action="append",
        default=[],
        metavar="KEYEXPR",
        help="replay only the keys this key expression matches (repeatable)",
    )
    p.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    p.add_argument(
        "--restamp",
        action="store_true",
        help="shift every message's time stamps to now (the services' freshness checks then "
        "see the data as live)",
    )
