"""`deixis record FILE.mcap [KEYEXPR...]`: every sample of the cell (or of KEYEXPRs) to MCAP.

Progress once a second on stderr; Ctrl-C, SIGTERM or `--seconds` stop it and finish the file
(summary and indexes). Exit 0, 1 when the file could not be written, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import statistics
import sys
from pathlib import Path
from typing import Any

from cli.args import positive
from cli.echo import check_keyexpr
from cli.view_extra import missing_view
from schemas.jsonview import dumps
from services.recorder.child import READY_TEXT
from settings import Settings

MB = 1e6


def bad_arguments(path: Path, keyexprs: list[str]) -> str | None:
    """What is wrong with the output file or the key expressions, else None."""
    if path.is_dir():
        return f"{path} is a directory: give a file name such as {path / 'cell.mcap'}"
    if not path.parent.is_dir():
        return f"directory {path.parent} does not exist: create it or record elsewhere"
    for keyexpr in keyexprs:
        refused = check_keyexpr(keyexpr)
        if refused is not None:
            return (
                f"{keyexpr!r} is not a Zenoh key expression: {refused} "
                "(e.g. 'deixis/demo/**' or 'deixis/*/camera/*/frame')"
            )
    return None


async def _record(settings: Settings, args: argparse.Namespace, path: Path) -> int:
    import zenoh

    from services.recorder.record import Recorder, default_keyexprs, latest_value_keys
    from services.runtime.node import Node
    from services.runtime.session import unreachable, wait_linked

    keyexprs = list(args.keyexpr) or default_keyexprs(settings.cell)
    chosen = [zenoh.KeyExpr(k) for k in keyexprs]
    query_keys = [
        k
        for k in latest_value_keys(settings.cell)
        if any(c.intersects(zenoh.KeyExpr(k)) for c in chosen)
    ]
    node = Node("record", settings, announce=False)
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    if not await wait_linked(node.session):
        print(
            f"deixis record: {unreachable(settings.zenoh)}; recording whatever comes",
            file=sys.stderr,
        )
    recorder = Recorder(
        node.session, path, keyexprs, query_keys=query_keys, compression=args.compression
    )
    recorder.start()
    if args.seconds is not None:
        loop.call_later(args.seconds, stop.set)
    print(
        f"{READY_TEXT} {' '.join(keyexprs)} to {path} ({args.compression}); "
        + (f"stopping after {args.seconds:g} s" if args.seconds else "Ctrl-C stops"),
        file=sys.stderr,
        flush=True,
    )

    async def report() -> None:
        while True:
            await asyncio.sleep(1.0)
            p = recorder.progress()
            print(
                f"deixis record: {p.seconds:6.1f} s, {p.messages} messages, "
                f"{p.payload_bytes / MB:.1f} MB received, {p.file_bytes / MB:.1f} MB written"
                + (f", {p.dropped} dropped" if p.dropped else ""),
                file=sys.stderr,
                flush=True,
            )

    progress = None if args.quiet else asyncio.create_task(report())
    await stop.wait()
    if progress is not None:
        progress.cancel()
    done = await asyncio.to_thread(recorder.stop)
    await node.close()
    summary: dict[str, Any] = {
        "file": str(path),
        "seconds": round(done.seconds, 3),
        "messages": done.messages,
        "payload_mb": round(done.payload_bytes / MB, 3),
        "file_mb": round(done.file_bytes / MB, 3),
        "mb_per_s": round(done.payload_bytes / MB / done.seconds, 3) if done.seconds else 0.0,
        "dropped": done.dropped,
        "queue_max": done.queue_max,
        "queue_max_mb": round(done.queue_max_bytes / MB, 3),
        "write_lag_ms": _quantiles(recorder.lag_ms),
        "keys": dict(sorted(recorder.per_key.items())),
        "error": recorder.error,
    }
    print(
        f"deixis record: wrote {done.messages} messages ({done.payload_bytes / MB:.1f} MB, "
        f"{done.file_bytes / MB:.1f} MB on disk) in {done.seconds:.1f} s to {path}; "
        f"{done.dropped} dropped, writer queue at most {done.queue_max}",
        file=sys.stderr,
        flush=True,
    )
    if recorder.error is not None:
        print(f"deixis record: {recorder.error}", file=sys.stderr)
    if args.json:
        print(dumps(summary), flush=True)
    return 1 if recorder.error is not None else 0


def _quantiles(values: list[float]) -> dict[str, float | None]:
    """Median and p99 (None without values)."""
    if not values:
        return {"median": None, "p99": None}
    ordered = sorted(values)
    return {
        "median": round(statistics.median(ordered), 3),
        "p99": round(ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))], 3),
    }


def run(settings: Settings, args: argparse.Namespace) -> int:
    if missing_view("deixis record"):
        return 2
    path = Path(args.file)
    wrong = bad_arguments(path, list(args.keyexpr))
    if wrong is not None:
        print(f"deixis record: {wrong}", file=sys.stderr)
        return 2
    return asyncio.run(_record(settings, args, path))


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "file", metavar="FILE.mcap", help="the recording to write (replaced if it exists)"
    )
    p.add_argument(
        "keyexpr",
        nargs="*",
        metavar="KEYEXPR",
        help="key expressions to record (default every key of the cell, deixis/{cell}/**)",
    )
    p.add_argument("--seconds", type=positive, default=None, help="stop after this long")
    p.add_argument(
        "--compression",
        choices=["zstd", "lz4", "none"],
        default="zstd",
        help="chunk compression (default zstd)",
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary as the last line")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
