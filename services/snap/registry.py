"""Strategies by name: a new strategy is one new file plus one line here (its class, which
carries its name and, if it has one, its settings class)."""

from __future__ import annotations

from services.snap.base import Strategy
from services.snap.gesture_pick import GesturePick
from services.snap.gesture_place import GesturePlace
from services.snap.speech_location import SpeechLocation
from services.snap.speech_object import SpeechObject
from settings import Settings, SettingsError
from settings.plugins import registry

STRATEGIES: dict[str, type[Strategy]] = registry(
    GesturePick,
    GesturePlace,
    SpeechObject,
    SpeechLocation,
    # gesture-pick with a group in the goal, hostable under its own name.
    aliases={"gesture-object": GesturePick},
)


def strategy_class(name: str) -> type[Strategy]:
    if name not in STRATEGIES:
        raise KeyError(f"unknown strategy {name!r}: choose from {', '.join(sorted(STRATEGIES))}")
    return STRATEGIES[name]


def check_snap_settings(settings: Settings) -> None:
    """Hosted strategies are known and every `[snap.<strategy>]` table is valid."""
    unknown = [n for n in settings.snap.strategies if n not in STRATEGIES]
    if unknown:
        raise SettingsError(
            f"snap.strategies: unknown {unknown}; choose from {', '.join(sorted(STRATEGIES))}"
        )
    settings.snap.check_plugins(STRATEGIES.values())
