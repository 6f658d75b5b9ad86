"""`deixis`: one command, a subcommand per job, listed in `COMMANDS`.

Each command module registers its own parser (`register`) and handler (`run`). Only the module
of the command being run is imported, so `deixis run pointer` loads the pointer and nothing of
the lab. Bad settings exit 2 with the field named; a Zenoh session that cannot open or listen
exits 1 with one line; anything unforeseen too (its traceback only with --log-level DEBUG).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from cli.args import add_settings_args
from services.runtime.logs import setup_logging
from settings import Settings, SettingsDeprecation, SettingsError, load_settings


@dataclass(frozen=True)
class Command:
    """One `deixis NAME`: the module that has `register(parser)` and `run(settings, args)`."""

    name: str
    module: str
    help: str
    #: Loads the cell's settings before `run`; a command whose output is the same for every
    #: cell says so here, and takes --log-level but not --cell or --set.
    uses_settings: bool = True
    #: Log level without --log-level, when not the cell's `log.level`.
    log_level: str | None = None


COMMANDS: tuple[Command, ...] = (
    Command("up", "cli.up", "start the cell's services as processes on a local network"),
    Command("run", "cli.run_cmd", "run one service (what systemd units call)"),
    Command("echo", "cli.echo", "print decoded messages on a key expression as JSON lines"),
    Command("task", "cli.task_cmd", "ask the orchestrator for a task and follow it"),
    Command("say", "cli.say_cmd", "publish a transcript, as if the operator had said TEXT"),
    Command("health", "cli.health", "exit 0 if a service's status says running (health checks)"),
    Command("pose", "cli.pose_cmd", "run a pose backend on one photo"),
    Command("board", "cli.board_cmd", "draw the printable calibration board (PDF or PNG)"),
    Command("calibrate", "cli.calibrate_cmd", "calibrate the workspace (table) from the camera"),
    Command(
        "schema",
        "cli.schema_cmd",
        "write JSON Schema (schemas/json/), golden payloads and the service manifest",
        uses_settings=False,
    ),
    Command(
        "router",
        "cli.router_cmd",
        "a Zenoh router for PCs without zenohd (Python session)",
        log_level="WARNING",
    ),
    Command("certs", "cli.certs_cmd", "make the cell CA and mutual-TLS certificates"),
    Command(
        "install-units",
        "cli.units",
        "write the systemd units for this installation",
        uses_settings=False,
    ),
    Command(
        "evaluate",
        "cli.evaluate_cmd",
        "the reference's evaluation protocols, deixis and reference side by side",
    ),
    Command("bench", "cli.bench_cmd", "measure the live pipeline (no WHAT: all)"),
    Command("view", "cli.view_cmd", "a Foxglove live view of the cell (WebSocket server)"),
    Command("record", "cli.record_cmd", "record every Zenoh key of the cell (or KEYEXPRs) to MCAP"),
    Command("replay", "cli.replay_cmd", "put a recording back on its Zenoh keys, on time"),
    Command("export", "cli.export_cmd", "convert a recording for ROS 2 users (a rosbag2 bag)"),
)
BY_NAME = {c.name: c for c in COMMANDS}

Handler = Callable[[Settings | None, argparse.Namespace], int]


def _module(command: Command) -> ModuleType:
    return importlib.import_module(command.module)


def _chosen(argv: Sequence[str]) -> str | None:
    """The subcommand in `argv`: the first word that names one (options come after it)."""
    return next((a for a in argv if a in BY_NAME), None)


def build_parser(full: bool = True, only: str | None = None) -> argparse.ArgumentParser:
    """Every command's parser (`full`), or only `only`'s, the others reduced to their help."""
    parser = argparse.ArgumentParser(
        prog="deixis", description="Pointing-gesture target selection over Zenoh."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        p = sub.add_parser(command.name, help=command.help, description=command.help)
        if full or command.name == only:
            module = _module(command)
            module.register(p)
            # A command with subcommands gives each of them the settings options itself
            # (argparse lets a subcommand's defaults overwrite its parent's values).
            if not getattr(module, "SETTINGS_ON_SUBCOMMANDS", False):
                add_settings_args(p, cell=command.uses_settings)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    args = build_parser(full=False, only=_chosen(words)).parse_args(words)
    command = BY_NAME[args.command]
    module = _module(command)
    handler: Handler = module.run
    _show_deprecations()
    try:
        settings = load_settings(args.cell, args.overrides) if command.uses_settings else None
        level = args.log_level or command.log_level or (settings.log.level if settings else "INFO")
        log_name: Callable[[argparse.Namespace], str] = getattr(module, "log_name", _deixis)
        setup_logging(level, log_name(args))
        return handler(settings, args)
    except SettingsError as exc:
        print(f"deixis: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except ConnectionError as exc:  # a Zenoh session that cannot open or listen: one line
        print(f"deixis {command.name}: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:  # the last resort: every foreseen failure has its own message
        if logging.getLogger().isEnabledFor(logging.DEBUG):
            raise
        text = " ".join(str(exc).split())[:400] or "(no message)"
        print(
            f"deixis {command.name}: unexpected {type(exc).__name__}: {text} "
            "(--log-level DEBUG shows the traceback)",
            file=sys.stderr,
        )
        return 1


def _deixis(_: argparse.Namespace) -> str:
    return "deixis"


def _show_deprecations() -> None:
    """A setting spelled the old way: one line on stderr, never a traceback-like warning."""
    shown = warnings.showwarning

    def show(message: Any, category: type[Warning], *rest: Any, **kw: Any) -> None:
        if issubclass(category, SettingsDeprecation):
            print(f"deixis: warning: {message}", file=sys.stderr)
        else:
            shown(message, category, *rest, **kw)

    warnings.showwarning = show
    warnings.simplefilter("default", SettingsDeprecation)


if __name__ == "__main__":
    sys.exit(main())
