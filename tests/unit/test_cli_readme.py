"""The README's command table against the parser: every command and subcommand has a row, every
option of its parser is in that row, and no row names an option that does not exist."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from cli.main import COMMANDS, build_parser

README = Path(__file__).resolve().parents[2] / "README.md"
#: Options every command has, described once in the paragraph under the table.
COMMON = ("--cell", "--set", "--log-level")
OPTION = re.compile(r"--[a-z][a-z0-9-]*")


def _section() -> str:
    text = README.read_text(encoding="utf-8")
    start = text.index("\n## Commands\n")
    end = text.index("\n## ", start + 1)
    return text[start:end]


def _rows() -> list[tuple[list[str], str]]:
    """(words of the row's usage after `deixis`, the whole row) for each table row."""
    rows = []
    for line in _section().splitlines():
        if line.startswith("| `deixis "):
            usage = line.split("`", 2)[1].replace("\\|", "|")
            rows.append((usage.split()[1:], line))
    return rows


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _options(parser: argparse.ArgumentParser) -> set[str]:
    """The parser's long options, less --help and the common ones."""
    found = set()
    for action in parser._actions:
        longs = [o for o in action.option_strings if o.startswith("--")]
        if longs and longs[0] != "--help" and longs[0] not in COMMON:
            found.add(longs[0])
    return found


def _parsers() -> dict[tuple[str, ...], argparse.ArgumentParser]:
    """Every command's parser, and each subcommand's under (command, subcommand)."""
    out: dict[tuple[str, ...], argparse.ArgumentParser] = {}
    for name, parser in _subparsers(build_parser()).items():
        out[(name,)] = parser
        for sub, subparser in _subparsers(parser).items():
            out[(name, sub)] = subparser
    return out


def _covers(words: list[str], path: tuple[str, ...], has_subcommands: bool) -> bool:
    """Whether a row's usage words document `path`: `deixis CMD` for a command; `deixis CMD
    SUB`, `CMD A|B` or `CMD [SUB]` for a subcommand; `CMD [SUB] ...` also for a bare command
    whose subcommand is optional."""
    if not words or words[0] != path[0]:
        return False
    second = words[1] if len(words) > 1 else ""
    named = second.strip("[]").split("|")
    if len(path) == 2:
        return path[1] in named
    if not has_subcommands:
        return True
    return second.startswith("[") and not second.startswith("[--")


def _row_of(path: tuple[str, ...], parsers: dict[tuple[str, ...], argparse.ArgumentParser]) -> str:
    has_subcommands = bool(_subparsers(parsers[path]))
    rows = [row for words, row in _rows() if _covers(words, path, has_subcommands)]
    assert rows, f"README ## Commands has no row for `deixis {' '.join(path)}`"
    return " ".join(rows)


PARSERS = _parsers()
#: A command with subcommands but no options of its own needs no row of its own.
DOCUMENTED = [
    p for p, parser in PARSERS.items() if not (_subparsers(parser) and not _options(parser))
]


@pytest.mark.parametrize("path", DOCUMENTED, ids=[" ".join(p) for p in DOCUMENTED])
def test_every_command_has_a_row_naming_every_option(path: tuple[str, ...]) -> None:
    row = _row_of(path, PARSERS)
    mentioned = set(OPTION.findall(row))
    missing = sorted(_options(PARSERS[path]) - mentioned)
    assert not missing, f"`deixis {' '.join(path)}`: README row lacks {missing}"


def test_no_row_names_a_command_or_option_that_does_not_exist() -> None:
    for words, row in _rows():
        command = words[0]
        assert (command,) in PARSERS, f"README row for unknown command {command!r}"
        subs = _subparsers(PARSERS[(command,)])
        second = words[1].strip("[]").split("|") if len(words) > 1 else []
        named = [s for s in second if s in subs]
        known = set().union(
            _options(PARSERS[(command,)]), *(_options(PARSERS[(command, s)]) for s in named)
        )
        usage = row.split("`", 2)[1]
        extra = sorted(set(OPTION.findall(usage)) - known - set(COMMON))
        assert not extra, f"README row `deixis {command}` names {extra}, which it does not take"


def test_the_common_options_and_their_exceptions_are_said_under_the_table() -> None:
    section = _section()
    for option in COMMON:
        assert f"`{option}" in section, option
    paragraph = section[section.index("Every command takes") :]
    paragraph = paragraph[: paragraph.index("\n\n")]
    for command in COMMANDS:
        parser = PARSERS[(command.name,)]
        subparsers = list(_subparsers(parser).values()) or [parser]
        takes_cell = all(
            "--cell" in {o for a in p._actions for o in a.option_strings} for p in subparsers
        )
        assert takes_cell == command.uses_settings, command.name
        if not takes_cell:
            assert f"`{command.name}`" in paragraph, (
                f"README must say {command.name} takes no --cell"
            )
    assert "all interfaces" in section and "tcp/0.0.0.0:7447" in section
