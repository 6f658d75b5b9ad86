"""Sections whose sub-tables belong to plug-ins (pose backends, snap strategies).

A plug-in declares its own settings class next to its code and registers in one line; the
section here keeps each plug-in's table as written and hands it to that plug-in's class to
validate. So the contract stays at the bottom (it imports no service), and a new backend or
strategy never edits it. Errors name the full dotted field, as every other setting's do.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any, ClassVar, Protocol, TypeVar

from pydantic import ConfigDict, ValidationError, model_validator

from settings.base import Section, SettingsError

S = TypeVar("S", bound=Section)


class Named(Protocol):
    """A plug-in as far as its table goes: its name (the table is `table_name(name)`)."""

    name: ClassVar[str]


class Plugin(Named, Protocol):
    """What a registry entry offers: its name and, optionally, the class of its own table."""

    settings_class: ClassVar[type[Section] | None]


P = TypeVar("P", bound=Plugin)


def table_name(plugin_name: str) -> str:
    """The cell-file table of a plug-in: `yolo-pose` -> `yolo_pose` (TOML bare keys)."""
    return plugin_name.replace("-", "_")


def registry(*plugins: type[P], aliases: Mapping[str, type[P]] | None = None) -> dict[str, type[P]]:
    """Plug-ins by their own `name`: the registration line lists the class, never the name.
    `aliases` host a registered plug-in under a second name."""
    out: dict[str, type[P]] = {}
    for plugin in plugins:
        if plugin.name in out:
            raise ValueError(f"two plug-ins are named {plugin.name!r}")
        out[plugin.name] = plugin
    for alias, plugin in (aliases or {}).items():
        if alias in out or plugin not in out.values():
            raise ValueError(f"alias {alias!r} is taken or names an unregistered plug-in")
        out[alias] = plugin
    return out


class PluginSection(Section):
    """A strict section that also carries plug-in tables (extra keys whose values are tables)."""

    model_config = ConfigDict(extra="allow", frozen=True)
    #: The section's dotted name in the cell file, for error messages.
    section_name: ClassVar[str] = ""

    @model_validator(mode="after")
    def _extras_are_tables(self) -> PluginSection:
        for name, value in (self.model_extra or {}).items():
            if not isinstance(value, Mapping):
                raise ValueError(
                    f"unknown setting {name!r} (check the spelling; only a plug-in's "
                    "table may be added here)"
                )
        return self

    def plugin_tables(self) -> dict[str, dict[str, Any]]:
        return {k: dict(v) for k, v in (self.model_extra or {}).items()}

    def plugin_settings(self, plugin: type[Named], cls: type[S]) -> S:
        """The plug-in's table validated by its class; defaults when the file has none."""
        where = f"{self.section_name}.{table_name(plugin.name)}"
        raw = self.plugin_tables().get(table_name(plugin.name), {})
        try:
            return cls.model_validate(raw)
        except ValidationError as exc:
            raise SettingsError(f"invalid settings:\n{describe(exc, where)}") from exc

    def check_plugins(self, plugins: Iterable[type[Plugin]]) -> None:
        """Every table must belong to a registered plug-in and validate against its class."""
        known = {table_name(p.name): p for p in plugins}
        for name in self.plugin_tables():
            if name not in known:
                choices = ", ".join(sorted(known))
                raise SettingsError(
                    f"invalid settings:\n  {self.section_name}.{name}: unknown table "
                    f"(check the spelling; plug-in tables here: {choices})"
                )
            plugin = known[name]
            if plugin.settings_class is not None:
                self.plugin_settings(plugin, plugin.settings_class)


def describe(exc: ValidationError, prefix: str = "") -> str:
    """One line per error: the dotted field, what is wrong, and the value given."""
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err.get("loc", ()))
        if prefix:
            loc = f"{prefix}.{loc}" if loc else prefix
        detail = err.get("msg", "").removeprefix("Value error, ")
        if err.get("type") == "extra_forbidden":
            detail = "unknown setting (check the spelling)"
        lines.append(f"  {loc}: {detail} (got {err.get('input')!r})"[:300])
    return "\n".join(lines)
