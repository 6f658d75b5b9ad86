"""Argument types and option groups that several commands share."""

from __future__ import annotations

import argparse


def add_settings_args(parser: argparse.ArgumentParser) -> None:
    """`--cell`, `--set` and `--log-level`: every command takes them."""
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
