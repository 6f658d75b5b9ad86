"""`deixis bench [all|pipeline|pose|ros2|view|record|tls|soak]`: the live pipeline measured (lab
code, the `lab` extra; `view` and `record` also need the `view` extra, `tls` the `certs` one)."""

from __future__ import annotations

import argparse

from cli.args import add_settings_args, count, count_or_zero, positive
from cli.lab_extra import missing_lab
from cli.view_extra import missing_view
from settings import Settings

SETTINGS_ON_SUBCOMMANDS = True


def add_bench_args(parser: argparse.ArgumentParser, *, seconds: float, everything: bool) -> None:
    """Options of `deixis bench` (all) and `deixis bench pipeline`."""
    add_settings_args(parser)
    parser.add_argument(
        "--seconds", type=positive, default=seconds, help=f"measured window (default {seconds:g})"
    )
    parser.add_argument("--json", action="store_true", help="print the report as one JSON line")
    parser.add_argument(
        "--modes",
        choices=["deixis", "both"],
        default=None,
        help="pointer modes to run: deixis (the default) or both with the reference",
    )
    parser.add_argument(
        "--pose-backend",
        default=None,
        help="pose backend in the pipeline (default the cell's: blazepose in the demo cell)",
    )
    if everything:
        parser.add_argument(
            "--hold",
            type=positive,
            default=2.0,
            help="seconds the operator holds each gesture at an object (default 2)",
        )
        parser.add_argument(
            "--decision",
            choices=["posterior", "window"],
            default=None,
            help="how snap decides the timed selections (snap.decision; default the cell's)",
        )
        parser.add_argument(
            "--pings", type=count, default=200, help="measured Zenoh round trips (default 200)"
        )
        parser.add_argument(
            "--model-runs",
            type=count_or_zero,
            default=100,
            help="in-process pose model runs when the pipeline's pose is simulated (0: none)",
        )


def register(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Without WHAT, or with `all`: latency per hop, throughput, time to select, "
        "peak RSS per service and the raw Zenoh floor, in one run."
    )
    add_bench_args(p, seconds=60.0, everything=True)
    bench = p.add_subparsers(dest="bench", required=False, metavar="[WHAT]")
    b = bench.add_parser("all", help="everything below in one run (the default)")
    add_bench_args(b, seconds=60.0, everything=True)
    b = bench.add_parser("pipeline", help="frame -> pointed point latency through real processes")
    add_bench_args(b, seconds=20.0, everything=False)
    b = bench.add_parser(
        "view", help="what deixis view with one viewer adds to frame -> pointed point latency"
    )
    add_bench_args(b, seconds=20.0, everything=False)
    b.add_argument(
        "--rounds", type=count, default=2, help="windows without, then with the view (default 2)"
    )
    b = bench.add_parser("pose", help="pose inference and frame -> People2D latency, 640x480")
    add_settings_args(b)
    b.add_argument("--seconds", type=positive, default=10.0, help="end-to-end run length")
    b.add_argument("--frames", type=count, default=200, help="in-process inference runs")
    b.add_argument("--json", action="store_true", help="print the report as one JSON line")
    b = bench.add_parser(
        "ros2",
        help="what ROS 2 adds to a pointed point: PointedPoint -> PointStamped at a subscriber",
    )
    add_settings_args(b)
    b.add_argument("--seconds", type=positive, default=10.0, help="measured window (default 10)")
    b.add_argument(
        "--pipeline",
        action="store_true",
        help="the pointer's own points, with camera, pose and pointer running beside the node",
    )
    b.add_argument(
        "--via",
        choices=["pointer", "node"],
        default="pointer",
        help="who puts the PointStamped (ros2.points_from): the pointer itself (default) or the "
        "ros2 node, relaying",
    )
    b.add_argument("--json", action="store_true", help="print the report as one JSON line")
    b = bench.add_parser(
        "soak", help="the demo cell for a long run: RSS slope, queues, drops, goals, fds"
    )
    add_settings_args(b)
    b.add_argument("--minutes", type=positive, default=60.0, help="run length (default 60)")
    b.add_argument(
        "--every", type=positive, default=60.0, help="seconds between printed lines (default 60)"
    )
    b.add_argument(
        "--goal-every",
        type=positive,
        default=2.0,
        help="seconds between the gesture-pick goals sent to snap (default 2)",
    )
    b.add_argument(
        "--max-slope",
        type=positive,
        default=5.0,
        help="RSS slope per service that fails the run, MB/h (default 5)",
    )
    b.add_argument(
        "--warmup",
        type=positive,
        default=None,
        help="seconds left out of the RSS fits (default a sixth of the run, at most 300)",
    )
    b.add_argument("--json", action="store_true", help="print the report as one JSON line")
    b = bench.add_parser(
        "tls", help="mutual TLS against TCP: round trips through a router, session open"
    )
    add_settings_args(b)
    b.add_argument("--rounds", type=count, default=300, help="round trips per case (default 300)")
    b.add_argument("--opens", type=count, default=30, help="session opens per case (default 30)")
    b.add_argument("--json", action="store_true", help="print the report as one JSON line")
    b = bench.add_parser("record", help="record the demo at 30 fps (colour + depth): any drops?")
    add_settings_args(b)
    b.add_argument("--seconds", type=positive, default=20.0, help="recorded window (default 20)")
    b.add_argument(
        "--pose-backend",
        default=None,
        help="pose backend in the pipeline (default the cell's: blazepose in the demo cell)",
    )
    b.add_argument("--out", metavar="FILE.mcap", default=None, help="keep the recording here")
    b.set_defaults(modes=None)
    b.add_argument("--json", action="store_true", help="print the report as one JSON line")


def run(settings: Settings, args: argparse.Namespace) -> int:
    if missing_lab("deixis bench"):
        return 2
    if args.bench == "ros2":
        from cli.ros2_extra import missing_ros2

        if missing_ros2("deixis bench ros2"):
            return 2
        from lab.bench.ros2 import run_bench_ros2

        return run_bench_ros2(settings, args)
    if args.bench == "view":
        return _bench_view(args)
    if args.bench == "soak":
        from lab.bench.soak import run_soak

        return run_soak(settings, args)
    if args.bench == "tls":
        return _bench_tls(settings, args)
    if args.bench == "record":
        if missing_view("deixis bench record"):
            return 2
        from lab.bench.record import run_record_bench

        return run_record_bench(settings, args)
    from lab.bench.live import run_bench

    return run_bench(settings, args)


def _bench_view(args: argparse.Namespace) -> int:
    """`deixis bench view`: the view extra too (the lab extra, with `websockets` for its one
    Foxglove client, was checked for every bench)."""
    import sys

    if missing_view("deixis bench view"):
        return 2
    import asyncio

    from lab.bench.live import BenchFailed
    from lab.view.bench import bench_view, human
    from schemas.jsonview import dumps

    try:
        report = asyncio.run(bench_view(args))
    except BenchFailed as exc:
        print(f"deixis bench view: {exc}", file=sys.stderr)
        return 1
    print(dumps(report) if args.json else human(report), flush=True)
    failed = {n: c for n, c in report["exit_codes"].items() if c != 0}
    if failed:
        print(f"deixis bench view: services exited uncleanly: {failed}", file=sys.stderr)
        return 1
    return 0


def _bench_tls(settings: Settings, args: argparse.Namespace) -> int:
    """`deixis bench tls`: certificates from `deixis certs` (the certs extra) in a temporary
    directory, then the bench (lab code, which cannot import the command's cert maker)."""
    import tempfile
    from pathlib import Path

    from cli import certs_cmd

    if certs_cmd.missing_certs():
        return 2
    from cli import certs
    from lab.bench.tls import run_bench_tls

    with tempfile.TemporaryDirectory(prefix="deixis-bench-tls-") as tmp:
        out = Path(tmp)
        ca = certs.make_ca(settings.cell, days=1)
        certs.write_pair(out, "ca", ca)
        (out / "trust.pem").write_bytes(ca.cert_pem)
        router = certs.issue(ca, "router", server_names=["localhost", "127.0.0.1"], days=1)
        certs.write_pair(out, "router", router)
        for name in ("ping", "pong"):
            certs.write_pair(out, name, certs.issue(ca, name, server_names=[], days=1))
        return run_bench_tls(out, args)
