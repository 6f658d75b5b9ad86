"""The cell-file contract: one pydantic section per module, beside the wire contract (`schemas`).

Every layer imports its section from here; this package imports nothing but `schemas`.
"""

from settings.base import BOTH_HANDS, Hand, Section, SettingsError
from settings.cell import Settings
from settings.load import DEFAULT_CELL_FILE, SettingsDeprecation, load_settings, parse_value

__all__ = [
    "BOTH_HANDS",
    "DEFAULT_CELL_FILE",
    "Hand",
    "Section",
    "Settings",
    "SettingsDeprecation",
    "SettingsError",
    "load_settings",
    "parse_value",
]
