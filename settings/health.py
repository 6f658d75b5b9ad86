"""`[health]`: when a service's streaming inputs count as stale, and what a second instance of a
service in the same cell meets."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from settings.base import Section


class HealthSettings(Section):
    stale_periods: float = Field(
        default=5.0,
        gt=0,
        description="a required stream silent this many camera frame periods (camera.fps) "
        "makes its service degraded; a stream slower than the camera gets as many of its own",
    )
    stale_s: float | None = Field(
        default=None, gt=0, description="a fixed staleness threshold in seconds instead"
    )
    duplicates: Literal["refuse", "warn"] = Field(
        default="refuse",
        description="a second instance of a service name in the cell exits (refuse) or logs "
        "(warn); deliberate second instances take their own name (`deixis run S --name N`)",
    )

    def stale_after_s(self, fps: float) -> float:
        """The floor of every stream's staleness threshold, in seconds."""
        return self.stale_s if self.stale_s is not None else self.stale_periods / fps
