"""`deixis run SERVICE [--name NAME]`: one service in this process, as a systemd unit runs it."""

from __future__ import annotations

import argparse
import sys

from schemas.keys import chunk
from settings import Settings


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("service")
    p.add_argument(
        "--name",
        default=None,
        help="instance name for its status key and liveliness (default: the service), "
        "e.g. a second snap instance",
    )


def log_name(args: argparse.Namespace) -> str:
    return str(args.service)


def run(settings: Settings, args: argparse.Namespace) -> int:
    from services.registry import SERVICES, service_body, service_manifest
    from services.runtime.lifecycle import run as run_service

    if args.service not in SERVICES:
        print(
            f"deixis: unknown service {args.service!r}: choose one of "
            f"{', '.join(sorted(SERVICES))}",
            file=sys.stderr,
        )
        return 2
    if args.service == "ros2":
        from cli.ros2_extra import missing_ros2  # only here: `deixis run` imports no other command

        if missing_ros2("deixis run ros2"):
            return 2
    if args.service == "view":
        from cli.view_extra import missing_view

        if missing_view("deixis run view"):
            return 2
    name = args.name or args.service
    try:
        chunk(name, "service name")
    except ValueError as exc:
        print(f"deixis: --name: {exc}", file=sys.stderr)
        return 2
    return run_service(name, settings, service_body(args.service), service_manifest(args.service))
