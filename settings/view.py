"""The `[view]` section: the Foxglove live view's server, and how much of the cell it streams.

The view is an observer: every rate here is what a person watching needs, far below the
pipeline's own, so the view never competes with it for the two cores of a cell PC.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from settings.base import Section


class ViewSettings(Section):
    """`deixis view` / `deixis run view`: where it listens and what it sends how often."""

    host: str = Field(
        default="127.0.0.1",
        min_length=1,
        description="interface the WebSocket server binds; 0.0.0.0 for viewers on other PCs",
    )
    port: int = Field(default=8765, ge=0, le=65535, description="0: any free port (logged)")
    image_hz: float = Field(
        default=10.0,
        gt=0.0,
        le=30.0,
        description="colour, depth and projection images per second: enough to follow a "
        "gesture by eye, a third of the camera's 30 fps to encode",
    )
    scene_hz: float = Field(
        default=10.0,
        gt=0.0,
        le=30.0,
        description="3D scene and transforms per second: rays and pointed points move smoothly",
    )
    jpeg_quality: int = Field(default=80, ge=10, le=100, description="colour and depth JPEGs")
    depth_near_m: float = Field(default=0.3, ge=0.0, description="depth colour map's near end")
    depth_far_m: float = Field(default=2.5, gt=0.0, description="depth colour map's far end")
    frustum_depth_m: float = Field(
        default=0.3, gt=0.0, description="how far the drawn camera frustum reaches"
    )
    winner_hold_s: float = Field(
        default=3.0, ge=0.0, description="how long a commanded target stays highlighted"
    )
    client_backlog: int = Field(
        default=64,
        ge=1,
        description="messages buffered per viewer; a slow viewer loses the oldest, the cell "
        "never waits for it",
    )

    @model_validator(mode="after")
    def _depth_range(self) -> ViewSettings:
        if self.depth_far_m <= self.depth_near_m:
            raise ValueError(
                f"view.depth_far_m ({self.depth_far_m:g}) must be beyond view.depth_near_m "
                f"({self.depth_near_m:g})"
            )
        return self
