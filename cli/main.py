"""`deixis`: one command, a subcommand per job. Bad settings exit 2 with the field named."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from services.runtime.logs import setup_logging
from settings import Settings, SettingsError, load_settings


def add_settings_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cell", help="cell file (TOML); default $DEIXIS_CELL or the demo cell")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a setting, e.g. --set sim.seed=7 (repeatable)",
    )
    parser.add_argument("--log-level", default=None, help="DEBUG, INFO, WARNING, ERROR")


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text}")
    return value


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text}")
    return value


def _count_or_zero(text: str) -> int:
    return 0 if text.strip() == "0" else _count(text)


def add_bench_args(parser: argparse.ArgumentParser, *, seconds: float, everything: bool) -> None:
    """Options of `deixis bench` (all) and `deixis bench pipeline`."""
    add_settings_args(parser)
    parser.add_argument(
        "--seconds", type=_positive, default=seconds, help=f"measured window (default {seconds:g})"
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
        help="pose backend to measure (default the cell's; its simulated one becomes movenet)",
    )
    if everything:
        parser.add_argument(
            "--hold",
            type=_positive,
            default=2.0,
            help="seconds the operator holds each gesture at an object (default 2)",
        )
        parser.add_argument(
            "--pings", type=_count, default=200, help="measured Zenoh round trips (default 200)"
        )
        parser.add_argument(
            "--model-runs",
            type=_count_or_zero,
            default=100,
            help="in-process pose model runs when the pipeline's pose is simulated (0: none)",
        )


def settings_from(args: argparse.Namespace) -> Settings:
    return load_settings(args.cell, args.overrides)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="deixis", description="Pointing-gesture target selection over Zenoh."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("up", help="start the cell's services as processes on a local network")
    add_settings_args(p)
    p.add_argument("--seconds", type=float, default=None, help="stop after this long")
    p.add_argument("--json", action="store_true", help="print a JSON summary as the last line")
    p.add_argument("--quiet", action="store_true", help="no periodic progress lines")

    p = sub.add_parser("run", help="run one service (what systemd units call)")
    p.add_argument("service")
    p.add_argument(
        "--name",
        default=None,
        help="instance name for its status key and liveliness (default: the service), "
        "e.g. a second snap instance",
    )
    add_settings_args(p)

    p = sub.add_parser("echo", help="print decoded messages on a key expression as JSON lines")
    p.add_argument("keyexpr")
    add_settings_args(p)
    p.add_argument("--count", type=int, default=0, help="stop after N messages")
    p.add_argument("--seconds", type=float, default=None, help="stop after this long")
    p.add_argument("--full", action="store_true", help="print binary fields in base64")

    p = sub.add_parser(
        "schema", help="write JSON Schema (schemas/json/) and golden payloads (schemas/examples/)"
    )
    p.add_argument(
        "--out", default=None, help="directory (default: schemas/json; payloads in OUT/examples)"
    )
    p.add_argument("--check", action="store_true", help="fail if the files are stale")

    p = sub.add_parser("pose", help="run a pose backend on one photo")
    p.add_argument("image", help="photo (any format OpenCV reads)")
    add_settings_args(p)
    p.add_argument("--backend", default=None, help="movenet (default), yolo-pose, rtmpose")
    p.add_argument("--model", default=None, help="ONNX model file (default: the bundled MoveNet)")
    p.add_argument("--json", action="store_true", help="print people as JSON")
    p.add_argument("--out", default=None, metavar="VIS.png", help="draw the skeletons here")

    p = sub.add_parser("board", help="draw the printable calibration board (PDF or PNG)")
    add_settings_args(p)
    p.add_argument("--kind", choices=["target", "grid"], default="target")
    p.add_argument("--out", required=True, metavar="FILE.pdf|FILE.png")
    p.add_argument("--dpi", type=float, default=None, help="PNG resolution (default 150)")
    p.add_argument("--tile", choices=["a4", "a3"], default=None, help="PDF on A4/A3 pages")

    p = sub.add_parser("calibrate", help="calibrate the workspace (table) from the camera")
    cal = p.add_subparsers(dest="calibrate", required=True, metavar="HOW")
    c = cal.add_parser("aruco", help="from the board's ArUco markers 100-103")
    add_settings_args(c)
    c.add_argument("--samples", type=int, default=None, help="poses per marker (default 20)")
    c.add_argument(
        "--timeout", type=float, default=None, help="seconds to see all markers (default 30)"
    )
    c.add_argument("--json", action="store_true", help="print the result as the last line")
    c.add_argument("--out", default=None, help="workspace file (default workspace.file)")
    c.add_argument("--csv", default=None, help="reference CSV (default: the file's .csv)")
    c = cal.add_parser("web", help="serve a page to click the table's corners")
    add_settings_args(c)
    c.add_argument("--port", type=int, default=None, help="default 8090; 0 = any free port")
    c.add_argument("--host", default=None, help="default 127.0.0.1")
    c.add_argument("--out", default=None, help="workspace file (default workspace.file)")

    p = sub.add_parser("task", help="ask the orchestrator for a task and follow it")
    p.add_argument("task", choices=["pick", "place", "give"])
    add_settings_args(p)
    p.add_argument("--timeout", type=float, default=30.0, help="seconds before the task aborts")
    p.add_argument("--object", default=None, help="object or group already named")
    p.add_argument("--criterion", choices=["speed", "fusion"], default=None)

    p = sub.add_parser("say", help="publish a transcript, as if the operator had said TEXT")
    p.add_argument("text")
    add_settings_args(p)
    p.add_argument("--language", default="en")
    p.add_argument("--confidence", type=float, default=1.0)
    p.add_argument("--partial", action="store_true", help="not final (selects nothing)")

    p = sub.add_parser("health", help="exit 0 if a service's status says running (health checks)")
    p.add_argument("service")
    add_settings_args(p)
    p.add_argument("--timeout", type=float, default=None, help="seconds to wait for its status")

    p = sub.add_parser("router", help="a Zenoh router for PCs without zenohd (Python session)")
    p.add_argument("--config", default=None, help="router JSON5 config (deploy/zenoh/router.json5)")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("--cfg", action="append", default=[], metavar="KEY:JSON5", help="override")

    p = sub.add_parser("install-units", help="write the systemd units for this installation")
    p.add_argument("--prefix", default="/etc/systemd/system", help="directory to write them to")
    p.add_argument("--etc", default="/etc/deixis", help="where deixis.env and configs live")
    p.add_argument("--user", default="deixis", help="the user the services run as")
    p.add_argument("--exe", default=None, help="deixis executable (default: this venv's)")

    p = sub.add_parser(
        "evaluate", help="the reference's evaluation protocols, deixis and reference side by side"
    )
    ev = p.add_subparsers(dest="evaluate", required=True, metavar="PROTOCOL")
    e = ev.add_parser("accuracy", help="10 board targets, N localized gestures per target and hand")
    add_settings_args(e)
    e.add_argument("--source", choices=["sim", "live"], default="sim", help="default sim")
    e.add_argument("--samples", type=int, default=100, help="gestured points per target and hand")
    e.add_argument("--targets", default=None, help="comma-separated board targets (default all)")
    e.add_argument(
        "--hands", default="dominant,non_dominant", help="dominant, non_dominant or both (default)"
    )
    e.add_argument(
        "--dominant",
        choices=["right", "left"],
        default=None,
        help="live: the operator's dominant hand (default right); sim: sim.operator.handedness",
    )
    e.add_argument(
        "--timeout",
        type=float,
        default=60.0,
        help="live: seconds to wait for each gesture and for the markers (default 60)",
    )
    e.add_argument("--json", action="store_true", help="print the summary JSON as the last line")
    e.add_argument("--out", default=None, help="write results.json, results.md and PNG plots here")
    e.add_argument(
        "--fit-correction",
        default=None,
        metavar="FILE",
        help="write the per-hand table correction fitted on this run (pointer.correction_file)",
    )
    e = ev.add_parser("pick", help="four bolts in a square of side l; success rate per l")
    add_settings_args(e)
    e.add_argument("--sides", default="40,30,20,10,8,6,4,2", help="square sides l in cm")
    e.add_argument("--selections", type=int, default=10, help="selections per bolt")
    e.add_argument(
        "--wait-ambiguous",
        action="store_true",
        help="goals wait out ambiguous gestures (deixis's default) instead of taking the nearest",
    )
    e.add_argument(
        "--hold", type=float, default=None, help="seconds each gesture holds (default from fps)"
    )
    e.add_argument("--json", action="store_true", help="print the summary JSON as the last line")
    e.add_argument("--out", default=None, help="write results.json, results.md and PNG plots here")
    e = ev.add_parser("place", help="square areas of side 20, 10, 5 cm; success rate and offset")
    add_settings_args(e)
    e.add_argument("--sizes", default="20,10,5", help="area sides in cm")
    e.add_argument("--places", type=int, default=5, help="places on the table per size (1-5)")
    e.add_argument("--selections", type=int, default=10, help="selections per area")
    e.add_argument(
        "--hold", type=float, default=None, help="seconds each gesture holds (default from fps)"
    )
    e.add_argument("--json", action="store_true", help="print the summary JSON as the last line")
    e.add_argument("--out", default=None, help="write results.json, results.md and PNG plots here")

    p = sub.add_parser(
        "bench",
        help="measure the live pipeline (no WHAT: all)",
        description="Without WHAT, or with `all`: latency per hop, throughput, time to select, "
        "peak RSS per service and the raw Zenoh floor, in one run.",
    )
    add_bench_args(p, seconds=60.0, everything=True)
    bench = p.add_subparsers(dest="bench", required=False, metavar="[WHAT]")
    b = bench.add_parser("all", help="everything below in one run (the default)")
    add_bench_args(b, seconds=60.0, everything=True)
    b = bench.add_parser("pipeline", help="frame -> pointed point latency through real processes")
    add_bench_args(b, seconds=20.0, everything=False)
    b = bench.add_parser("pose", help="pose inference and frame -> People2D latency, 640x480")
    add_settings_args(b)
    b.add_argument("--seconds", type=float, default=10.0, help="end-to-end run length")
    b.add_argument("--frames", type=int, default=200, help="in-process inference runs")
    b.add_argument("--json", action="store_true")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    level = getattr(args, "log_level", None)
    try:
        return _dispatch(args, level)
    except SettingsError as exc:
        print(f"deixis: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def _dispatch(args: argparse.Namespace, level: str | None) -> int:
    command = args.command
    if command == "schema":
        from cli.schema_cmd import run_schema

        return run_schema(args.out, args.check)
    if command == "install-units":
        from cli.units import run_install_units

        return run_install_units(args)
    if command == "router":
        from cli.router_cmd import run_router

        setup_logging(level or "WARNING", "router")
        return run_router(args)
    settings = settings_from(args)
    setup_logging(level or settings.log.level, args.service if command == "run" else "deixis")
    if command == "run":
        from services.registry import SERVICES, service_body
        from services.runtime.lifecycle import run

        if args.service not in SERVICES:
            print(
                f"deixis: unknown service {args.service!r}: choose one of "
                f"{', '.join(sorted(SERVICES))}",
                file=sys.stderr,
            )
            return 2
        from schemas.keys import chunk

        name = args.name or args.service
        try:
            chunk(name, "service name")
        except ValueError as exc:
            print(f"deixis: --name: {exc}", file=sys.stderr)
            return 2
        return run(name, settings, service_body(args.service))
    if command == "up":
        from cli.up import run_up

        return run_up(settings, args)
    if command == "echo":
        from cli.echo import run_echo

        return run_echo(settings, args)
    if command == "pose":
        from cli.pose_cmd import run_pose

        return run_pose(settings, args)
    if command == "board":
        from services.calibrate.board_cmd import run_board

        return run_board(settings, args)
    if command == "calibrate":
        if args.calibrate == "aruco":
            from services.calibrate.aruco_cmd import run_calibrate_aruco

            return run_calibrate_aruco(settings, args)
        from lab.calibrate_web.server import run_calibrate_web

        return run_calibrate_web(settings, args)
    if command == "task":
        from cli.task_cmd import run_task

        return run_task(settings, args)
    if command == "say":
        from cli.say_cmd import run_say

        return run_say(settings, args)
    if command == "health":
        from cli.health import run_health

        return run_health(settings, args)
    if command == "evaluate":
        from lab.evaluate.command import run_evaluate

        return run_evaluate(settings, args)
    if command == "bench":
        from lab.bench.live import run_bench

        return run_bench(settings, args)
    raise AssertionError(command)


if __name__ == "__main__":
    sys.exit(main())
