"""`[workspace]`: where the table comes from, and the printed board."""

from __future__ import annotations

from pydantic import Field

from settings.base import Section
from settings.board import BoardConfig


class WorkspaceSettings(Section):
    """The table: a calibrated workspace file, else corners in the camera frame (reference
    order), else the Workspace a camera source publishes (the simulated cell's board)."""

    corners: list[tuple[float, float, float]] = Field(default_factory=list)
    file: str | None = Field(default=None, description="workspace JSON from `deixis calibrate`")
    watch_s: float = Field(default=1.0, ge=0, description="file change poll period; 0 = never")
    board: BoardConfig = Field(
        default_factory=BoardConfig, description="the printed board: markers, size, targets"
    )
