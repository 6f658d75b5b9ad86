"""Reading a cell: the TOML file, then `DEIXIS_*` environment variables, then `--set key=value`.

A bad file, variable or override raises `SettingsError` with a message that names the field.
A key that moved keeps loading under its old spelling, with a `SettingsDeprecation` warning.
"""

from __future__ import annotations

import os
import tomllib
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from settings.base import SettingsError
from settings.cell import Settings
from settings.plugins import describe

DEFAULT_CELL_FILE = Path(__file__).resolve().parent / "cells" / "default.toml"
ENV_PREFIX = "DEIXIS_"
#: DEIXIS_* variables that are not settings: the cell file, the run script's and the tests' own.
RESERVED_ENV = frozenset({"DEIXIS_CELL", "DEIXIS_VENV", "DEIXIS_STATE_DIR"})
RESERVED_ENV_PREFIXES = ("DEIXIS_REQUIRE_", "DEIXIS_TEST_")
#: Old dotted spelling -> new one. The old one still loads, with a warning naming the new.
MOVED_KEYS: dict[str, str] = {
    "workspace.aruco": "calibrate.aruco",
    "workspace.web": "calibrate.web",
}


class SettingsDeprecation(FutureWarning):
    """A setting spelled the old way: it still works; the message names the new spelling."""


def parse_value(text: str) -> Any:
    """A `--set` value: a TOML literal when it parses as one (numbers, bools, arrays), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _assign(tree: dict[str, Any], dotted: str, value: Any, origin: str) -> None:
    parts = [p for p in dotted.split(".") if p]
    if not parts:
        raise SettingsError(f"{origin}: empty setting name")
    node = tree
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise SettingsError(f"{origin}: {dotted!r}: {part!r} is a value, not a section")
        node = child
    node[parts[-1]] = value


def _pop(tree: dict[str, Any], dotted: str) -> tuple[bool, Any]:
    parts = dotted.split(".")
    node: Any = tree
    for part in parts[:-1]:
        node = node.get(part) if isinstance(node, dict) else None
        if not isinstance(node, dict):
            return False, None
    if parts[-1] not in node:
        return False, None
    return True, node.pop(parts[-1])


def _merge(into: dict[str, Any], value: Any) -> Any:
    """The old spelling's tables under the new one's; the new spelling wins where both say."""
    if not isinstance(value, dict) or not isinstance(into, dict):
        return into
    out = dict(value)
    for key, new in into.items():
        out[key] = _merge(new, out[key]) if key in out else new
    return out


def move_old_keys(tree: dict[str, Any], where: str) -> None:
    """Rewrite every old spelling in `tree` to its new place, warning once for each."""
    for old, new in MOVED_KEYS.items():
        found, value = _pop(tree, old)
        if not found:
            continue
        warnings.warn(
            SettingsDeprecation(f"{where}: `{old}` is now `{new}`; the old spelling still loads"),
            stacklevel=3,
        )
        has_new, current = _pop(tree, new)
        _assign(tree, new, _merge(current, value) if has_new else value, where)


def _env_overrides(environ: Mapping[str, str]) -> list[tuple[str, Any, str]]:
    """`DEIXIS_SIM__SEED=7` -> ("sim.seed", 7); `__` separates sections."""
    out = []
    for name, raw in sorted(environ.items()):
        if (
            not name.startswith(ENV_PREFIX)
            or name in RESERVED_ENV
            or name.startswith(RESERVED_ENV_PREFIXES)
        ):
            continue
        dotted = name[len(ENV_PREFIX) :].lower().replace("__", ".")
        out.append((dotted, parse_value(raw), f"environment variable {name}"))
    return out


def _renamed(dotted: str) -> str:
    for old, new in MOVED_KEYS.items():
        if dotted == old or dotted.startswith(old + "."):
            warnings.warn(
                SettingsDeprecation(f"`{old}` is now `{new}`; the old spelling still loads"),
                stacklevel=4,
            )
            return new + dotted[len(old) :]
    return dotted


def cell_path(cell_file: str | Path | None, environ: Mapping[str, str] | None = None) -> Path:
    """The cell file in use: the argument, else `$DEIXIS_CELL`, else the built-in demo cell."""
    env = os.environ if environ is None else environ
    return Path(cell_file or env.get("DEIXIS_CELL") or DEFAULT_CELL_FILE)


def load_settings(
    cell_file: str | Path | None = None,
    overrides: Sequence[str] = (),
    environ: Mapping[str, str] | None = None,
) -> Settings:
    """Read the cell file (default: `$DEIXIS_CELL` or the built-in demo cell), then env, then --set."""
    env = os.environ if environ is None else environ
    path = cell_path(cell_file, env)
    if not path.is_file():
        what = "is a directory, not a file" if path.is_dir() else "does not exist"
        raise SettingsError(f"cell file {path} {what}: pass --cell PATH or set DEIXIS_CELL")
    try:
        tree: dict[str, Any] = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SettingsError(f"cell file {path} is not valid TOML: {exc}") from exc
    except OSError as exc:
        raise SettingsError(f"cell file {path} cannot be read: {exc.strerror or exc}") from exc
    move_old_keys(tree, f"cell file {path}")
    for dotted, value, origin in _env_overrides(env):
        _assign(tree, _renamed(dotted), value, origin)
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise SettingsError(f"--set {item!r}: expected key=value, e.g. --set sim.seed=7")
        _assign(tree, _renamed(key.strip()), parse_value(raw.strip()), f"--set {item}")
    if "config_file" not in tree.get("zenoh", {}) and env.get("ZENOH_CONFIG"):
        tree.setdefault("zenoh", {})["config_file"] = env["ZENOH_CONFIG"]
    try:
        return Settings.model_validate(tree)
    except ValidationError as exc:
        raise SettingsError(f"invalid settings (cell file {path}):\n{describe(exc)}") from exc
