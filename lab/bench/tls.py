"""`deixis bench tls`: what mutual TLS costs between two clients of one router, against TCP.

One `deixis router` process listens on a loopback TCP endpoint and on a loopback TLS endpoint
with mutual TLS (the certificates made by `deixis certs`, passed in by the command). Two client
sessions of this process connect over one or the other; `pong` puts every ping back, `ping`
times the round trip in its callback (client -> router -> client, twice). Payloads: a pointed
point's size and a frame's. Then the time to open a client session (the TLS handshake, both
certificates checked), over each transport.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from lab.bench.stats import stats
from services.launch import die_with_parent
from services.runtime.session import build_config
from settings.zenoh import ZenohSettings

#: Bytes of a msgpack PointedPoint (about) and of a 640x480 colour + depth Frame (about).
SIZES = {"point_300B": 300, "frame_1.5MB": 1_536_000}
WARMUP = 10
ROUND_TIMEOUT_S = 2.0
PING, PONG = "deixis/bench/tls/ping", "deixis/bench/tls/pong"


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def client_settings(endpoint: str, certs: Path, name: str) -> ZenohSettings:
    tls = {}
    if endpoint.startswith("tls/"):
        tls = {
            "tls_root_ca": str(certs / "trust.pem"),
            "tls_certificate": str(certs / f"{name}.pem"),
            "tls_private_key": str(certs / f"{name}.key"),
        }
    return ZenohSettings(mode="client", connect=[endpoint], listen=[], shared_memory=False, **tls)


def start_router(certs: Path, endpoints: list[str]) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "cli.main", "router"]
    for e in endpoints:
        cmd += ["--listen", e]
    cmd += [
        "--set",
        f"zenoh.tls_root_ca={certs / 'trust.pem'}",
        "--set",
        f"zenoh.tls_certificate={certs / 'router.pem'}",
        "--set",
        f"zenoh.tls_private_key={certs / 'router.key'}",
    ]
    env = {k: v for k, v in os.environ.items() if not k.startswith(("DEIXIS_", "ZENOH_"))}
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
        env=env,
        preexec_fn=die_with_parent,
    )
    assert proc.stderr is not None
    line = proc.stderr.readline()
    if "listening on" not in line:
        proc.kill()
        raise RuntimeError(f"the router did not start: {line}{proc.stderr.read()}")
    return proc


def round_trips(endpoint: str, certs: Path, size: int, rounds: int) -> tuple[list[float], int]:
    """Round-trip times (s) of `rounds` pings of `size` bytes, and how many were lost."""
    pong = zenoh.open(build_config(client_settings(endpoint, certs, "pong")))
    ping = zenoh.open(build_config(client_settings(endpoint, certs, "ping")))
    # Blocking, as commands are: the transport's time is measured, not congestion drops.
    block = zenoh.CongestionControl.BLOCK
    back = pong.declare_publisher(PONG, congestion_control=block)
    echo = pong.declare_subscriber(PING, lambda s: back.put(s.payload))
    arrived = threading.Event()
    want = [0]
    reply_at = [0.0]

    def on_reply(sample: zenoh.Sample) -> None:
        now = time.perf_counter()
        if struct.unpack_from("<Q", sample.payload.to_bytes()[:8])[0] == want[0]:
            reply_at[0] = now
            arrived.set()

    replies = ping.declare_subscriber(PONG, on_reply)
    out = ping.declare_publisher(PING, congestion_control=block)
    payload = bytearray(os.urandom(size))
    rtt: list[float] = []
    lost = 0

    def send(seq: int) -> float:
        want[0] = seq
        struct.pack_into("<Q", payload, 0, seq)
        arrived.clear()
        sent = time.perf_counter()
        out.put(bytes(payload))
        return sent

    try:
        deadline = time.monotonic() + 10.0  # the subscriptions reach the router
        seq = 0
        while time.monotonic() < deadline:
            seq += 1
            send(seq)
            if arrived.wait(0.2):
                break
        for i in range(WARMUP + rounds):
            seq += 1
            sent = send(seq)
            if not arrived.wait(ROUND_TIMEOUT_S):
                lost += 1
                continue
            if i >= WARMUP:
                rtt.append(reply_at[0] - sent)
    finally:
        for entity in (replies, out, echo, back):
            entity.undeclare()  # type: ignore[no-untyped-call]
        ping.close()  # type: ignore[no-untyped-call]
        pong.close()  # type: ignore[no-untyped-call]
    return rtt, lost


def open_times(endpoint: str, certs: Path, opens: int) -> list[float]:
    """Seconds from `zenoh.open` to a session linked to the router, `opens` times."""
    conf_settings = client_settings(endpoint, certs, "ping")
    times = []
    for _ in range(opens):
        conf = build_config(conf_settings)
        t0 = time.perf_counter()
        session = zenoh.open(conf)
        if session.info.routers_zid():
            times.append(time.perf_counter() - t0)
        session.close()  # type: ignore[no-untyped-call]
    return times


def bench_tls(certs: Path, rounds: int, opens: int) -> dict[str, Any]:
    endpoints = {
        "tcp": f"tcp/127.0.0.1:{_free_port()}",
        "tls": f"tls/127.0.0.1:{_free_port()}",
    }
    router = start_router(certs, list(endpoints.values()))
    report: dict[str, Any] = {"rounds": rounds, "opens": opens, "rtt_ms": {}, "open_ms": {}}
    try:
        for transport, endpoint in endpoints.items():
            for label, size in SIZES.items():
                rtt, lost = round_trips(endpoint, certs, size, rounds)
                entry = stats([t * 1000.0 for t in rtt])
                entry["lost"] = lost
                report["rtt_ms"][f"{transport}/{label}"] = entry
            report["open_ms"][transport] = stats(
                [t * 1000.0 for t in open_times(endpoint, certs, opens)]
            )
    finally:
        router.terminate()
        try:
            router.wait(timeout=10)
        except subprocess.TimeoutExpired:
            router.kill()
            router.wait()
    return report


def human(report: dict[str, Any]) -> str:
    lines = [
        f"round trips through one router, client -> router -> client and back "
        f"({report['rounds']} each; ms):"
    ]
    for name, s in report["rtt_ms"].items():
        lines.append(f"  {name:<18} median {s['median']:>8}  p99 {s['p99']:>8}  lost {s['lost']}")
    lines.append(f"client session open, linked to the router ({report['opens']} each; ms):")
    for name, s in report["open_ms"].items():
        lines.append(f"  {name:<18} median {s['median']:>8}  p99 {s['p99']:>8}  n {s['n']}")
    return "\n".join(lines)


def run_bench_tls(certs: Path, args: argparse.Namespace) -> int:
    report = bench_tls(certs, args.rounds, args.opens)
    print(json.dumps(report) if args.json else human(report), flush=True)
    lost = sum(s["lost"] for s in report["rtt_ms"].values())
    if lost:
        print(f"deixis bench tls: {lost} round trips lost", file=sys.stderr)
        return 1
    return 0
