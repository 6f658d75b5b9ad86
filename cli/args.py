"""Argument types and option groups that several commands share."""

from __future__ import annotations

import argparse

LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")


def add_settings_args(parser: argparse.ArgumentParser, *, cell: bool = True) -> None:
    """`--cell`, `--set` and `--log-level`: every command takes them, except that a command
    whose output is the same for every cell (`cell=False`) takes `--log-level` only."""
    if cell:
        parser.add_argument(
            "--cell", help="cell file (TOML); default $DEIXIS_CELL or the demo cell"
        )
        parser.add_argument(
            "--set",
            dest="overrides",
            action="append",
            default=[],
            metavar="KEY=VALUE",
            help="override a setting, e.g. --set sim.seed=7 (repeatable)",
        )
    parser.add_argument(
        "--log-level",
        type=str.upper,
        choices=LOG_LEVELS,
        default=None,
        metavar="LEVEL",
        help=", ".join(LOG_LEVELS) + " (default the cell's log.level)",
    )


def positive(text: str) -> float:
    """A positive, finite number (of seconds, usually)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text}")
    return value


def count(text: str) -> int:
    """A whole number of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text}")
    return value


def count_or_zero(text: str) -> int:
    return 0 if text.strip() == "0" else count(text)


def fraction(text: str) -> float:
    """A number from 0 to 1 (a confidence)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be between 0 and 1, got {text}")
    return value


def port(text: str) -> int:
    """A TCP port, 0 for any free one."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be 0 (any free port) to 65535, got {text}")
    return value


def seconds_or_zero(text: str) -> float:
    """A finite number of seconds, 0 allowed (0: do not wait)."""
    return 0.0 if text.strip() in ("0", "0.0") else positive(text)
