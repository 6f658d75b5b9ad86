"""`[log]`: log level and the rate limit on bad-input reports."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from settings.base import Section


class LogSettings(Section):
    level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"
    bad_input_interval_s: float = Field(default=10.0, ge=0.0, description="rate limit per kind+key")
