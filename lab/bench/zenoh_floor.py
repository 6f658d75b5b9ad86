"""The floor under the pipeline's hops: a raw Zenoh ping-pong between two processes.

`ping` puts a payload of the measured Frame size on `deixis/{cell}/bench/ping`; `pong`'s
subscriber callback puts the received payload back on `.../bench/pong`; `ping` stamps the
reply in its own callback. Both are ordinary peers opened from the cell's settings, like every
service, and join the benchmark's hub, so the path is the camera -> pose path minus deixis
(no msgpack, no validation, no asyncio). One round trip moves the payload twice.

Run as `python -m lab.bench.zenoh_floor pong|ping [--cell F] [--set K=V]...`; `ping` prints
`{"rtt_s": [...], "lost": n, "payload_bytes": n}` as its last line.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import struct
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import zenoh

from lab.bench.stats import floor_summary
from schemas import keys
from services.launch import die_with_parent
from services.runtime.session import open_session
from settings import Settings, load_settings

READY = "pong ready"
SEED = 0
#: Rounds before the measured ones (connection set-up, first allocations).
WARMUP_ROUNDS = 20
#: How long `ping` keeps trying before the first reply (peers are still joining the hub).
FIRST_REPLY_S = 20.0
ROUND_TIMEOUT_S = 2.0
CHILD_TIMEOUT_S = 120.0


def ping_key(settings: Settings) -> str:
    return f"{keys.cell_prefix(settings.cell)}/bench/ping"


def pong_key(settings: Settings) -> str:
    return f"{keys.cell_prefix(settings.cell)}/bench/pong"


def run_pong(settings: Settings) -> int:
    """Echo every ping until SIGINT/SIGTERM."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session(settings.zenoh)
    pub = session.declare_publisher(pong_key(settings))
    sub = session.declare_subscriber(ping_key(settings), lambda s: pub.put(s.payload))
    print(READY, flush=True)
    stop.wait()
    sub.undeclare()  # type: ignore[no-untyped-call]
    pub.undeclare()  # type: ignore[no-untyped-call]
    session.close()  # type: ignore[no-untyped-call]
    return 0


class _Replies:
    """The pong callback's side: arrival time of each numbered reply."""

    def __init__(self) -> None:
        self.arrived: dict[int, float] = {}
        self.sizes: list[int] = []
        self.event = threading.Event()

    def on_sample(self, sample: zenoh.Sample) -> None:
        now = time.perf_counter()  # before any copy: the transport's time, not ours
        data = sample.payload.to_bytes()
        if len(data) >= 8:
            (number,) = struct.unpack_from("<Q", data)
            self.arrived[number] = now
            self.sizes.append(len(data))
            self.event.set()


def run_ping(settings: Settings, size: int, count: int) -> int:
    """`count` measured round trips of a `size`-byte payload (fixed seed), one at a time."""
    size = max(size, 8)
    body = bytearray(np.random.default_rng(SEED).bytes(size))
    session = open_session(settings.zenoh)
    replies = _Replies()
    sub = session.declare_subscriber(pong_key(settings), replies.on_sample)
    pub = session.declare_publisher(ping_key(settings))

    def round_trip(number: int, timeout_s: float) -> float | None:
        struct.pack_into("<Q", body, 0, number)
        payload = zenoh.ZBytes(bytes(body))
        replies.event.clear()
        sent = time.perf_counter()
        pub.put(payload)
        deadline = sent + timeout_s
        while number not in replies.arrived:
            left = deadline - time.perf_counter()
            if left <= 0 or not replies.event.wait(left):
                return None
            replies.event.clear()
        return replies.arrived[number] - sent

    number = 0
    started = time.monotonic()
    while round_trip(number, 0.5) is None:  # the pong may not have joined yet
        number += 1
        if time.monotonic() - started > FIRST_REPLY_S:
            print(json.dumps({"error": "no pong within 20 s"}), flush=True)
            return 1
    for _ in range(WARMUP_ROUNDS):
        number += 1
        round_trip(number, ROUND_TIMEOUT_S)
    rtts: list[float] = []
    lost = 0
    for _ in range(count):
        number += 1
        rtt = round_trip(number, ROUND_TIMEOUT_S)
        if rtt is None:
            lost += 1
        else:
            rtts.append(rtt)
    sub.undeclare()  # type: ignore[no-untyped-call]
    pub.undeclare()  # type: ignore[no-untyped-call]
    session.close()  # type: ignore[no-untyped-call]
    print(json.dumps({"rtt_s": rtts, "lost": lost, "payload_bytes": size}), flush=True)
    return 0


def settings_args(cell_file: str | None, overrides: Sequence[str]) -> list[str]:
    args = ["--cell", cell_file] if cell_file else []
    for item in overrides:
        args += ["--set", item]
    return args


async def start_role(role: str, extra: list[str]) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "lab.bench.zenoh_floor",
        role,
        *extra,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
        stdin=asyncio.subprocess.DEVNULL,
        start_new_session=True,
        preexec_fn=die_with_parent if sys.platform == "linux" else None,
    )


async def stop_role(proc: asyncio.subprocess.Process) -> None:
    if proc.returncode is None:
        proc.send_signal(signal.SIGINT)
    try:
        await asyncio.wait_for(proc.communicate(), 5.0)
    except TimeoutError:
        proc.kill()
        await proc.wait()


async def zenoh_floor(
    cell_file: str | None, overrides: Sequence[str], payload_bytes: int, count: int
) -> dict[str, Any]:
    """Start pong, then ping, over the hub that must be open now; the floor's summary."""
    common = settings_args(cell_file, overrides)
    pong = await start_role("pong", common)
    ping: asyncio.subprocess.Process | None = None
    try:
        assert pong.stdout is not None
        line = await asyncio.wait_for(pong.stdout.readline(), CHILD_TIMEOUT_S)
        if line.decode().strip() != READY:
            err = (await pong.stderr.read()).decode()[-500:] if pong.stderr else ""
            return {"error": f"pong did not start: {err.strip() or line.decode()!r}"}
        ping = await start_role(
            "ping", [*common, "--size", str(payload_bytes), "--count", str(count)]
        )
        out, err_bytes = await asyncio.wait_for(ping.communicate(), CHILD_TIMEOUT_S)
    except TimeoutError:
        return {"error": f"the ping-pong took longer than {CHILD_TIMEOUT_S:.0f} s"}
    finally:
        if ping is not None and ping.returncode is None:
            await stop_role(ping)
        await stop_role(pong)
    lines = [x for x in out.decode().splitlines() if x.strip()]
    try:
        result = json.loads(lines[-1])
    except (IndexError, json.JSONDecodeError):
        return {"error": f"ping failed: {err_bytes.decode()[-500:].strip()}"}
    if "error" in result:
        return {"error": str(result["error"])}
    return floor_summary(
        [float(r) for r in result["rtt_s"]], int(result["payload_bytes"]), int(result["lost"])
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bench_zenoh", description=__doc__)
    parser.add_argument("role", choices=["ping", "pong"])
    parser.add_argument("--cell", default=None, help="the bench's cell file")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V")
    parser.add_argument("--size", type=int, default=1_536_000, help="payload bytes")
    parser.add_argument("--count", type=int, default=200, help="measured round trips")
    args = parser.parse_args(argv)
    settings = load_settings(args.cell, args.overrides)
    if args.role == "pong":
        return run_pong(settings)
    return run_ping(settings, args.size, args.count)


if __name__ == "__main__":
    sys.exit(main())
