"""The cell an evaluation runs against: real service processes around a local hub, with every
pointer mode on the same frames and one snap instance per mode.

deixis's own snap instance serves the usual keys (`snap/{strategy}`); the reference mode's
serves `snap/reference/{strategy}` and listens to `pointer/{cam}/{hand}/reference`, so one run
compares both algorithms on identical frames and keypoints. The reference's instance always
decides by the published rule (`snap.decision = "window"`); deixis's by the cell's setting.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from lab.evaluate.toml_literal import override
from schemas import keys
from schemas.base import Hand
from schemas.pointer import PointedPoint
from services.launch import LocalCell
from services.runtime.bridge import Policy
from services.runtime.node import Node
from settings import Settings, load_settings

MODES: tuple[str, ...] = ("deixis", "reference")
#: The reference's selection rule: N points within r, whatever the cell says.
REFERENCE_DECISION = "window"


def decision_of(settings: Settings, mode: str) -> str:
    """How `mode`'s snap instance decides gesture selections."""
    return settings.snap.decision if mode == MODES[0] else REFERENCE_DECISION


def snap_instance(mode: str) -> str:
    """The child (and status) name of a mode's snap instance."""
    return "snap" if mode == MODES[0] else f"snap-{mode}"


def snap_prefix(settings: Settings, mode: str, strategy: str) -> str:
    """Action prefix of `strategy` as served for pointer mode `mode`."""
    return keys.snap_action(settings.cell, strategy, None if mode == MODES[0] else mode)


def with_decision(overrides: Sequence[str], decision: str | None) -> list[str]:
    """The user's overrides plus `--decision` (deixis's snap.decision; the reference's instance
    overrides it back to the window rule)."""
    extra = [] if decision is None else [override("snap.decision", decision)]
    return [*overrides, *extra]


class EvalCell:
    """Start with `await start()`, stop with `await stop()`; `node` is the evaluator's own."""

    def __init__(
        self,
        cell_file: str | None,
        user_overrides: Sequence[str],
        protocol_overrides: Sequence[str],
        *,
        camera: bool = True,
        snap: bool = False,
        log_level: str | None = None,
        echo: bool = False,
    ) -> None:
        # The user's --set come first so they can change the scene and the operator; the
        # protocol's own (script, modes) come last because the protocol depends on them.
        self.overrides = [*user_overrides, *protocol_overrides, override("pointer.modes", MODES)]
        self.settings = load_settings(cell_file, self.overrides)
        self.camera = camera
        self.snap = snap
        self.cell = LocalCell(self.settings, cell_file, self.overrides, log_level, echo=echo)
        self.node: Node | None = None

    async def start(self) -> Node:
        """Hub first, then the evaluator's node (so it sees the first messages), then services."""
        if self.cell.needs_hub:
            self.cell.open_hub()
        self.node = Node("evaluate", self.settings, announce=False)
        names = (["camera"] if self.camera else []) + ["pose", "pointer"]
        await self.cell.start(names)
        if self.snap:
            for mode in MODES:
                extra = [override("snap.pointer_mode", mode)]
                if mode != MODES[0]:
                    extra.append(override("snap.variant", mode))
                    extra.append(override("snap.decision", REFERENCE_DECISION))
                await self.cell.start_instance(snap_instance(mode), "snap", extra)
        return self.node

    def crashed(self) -> list[str]:
        """Children that exited while the evaluation still needed them."""
        return [
            name
            for name, child in self.cell.children.items()
            if child.exit_code is not None and not child.stopping
        ]

    async def stop(self) -> bool:
        """Stop everything; True when every service exited cleanly."""
        await self.cell.stop()
        if self.node is not None:
            await self.node.close()
            self.node = None
        self.cell.close_hub()
        return self.cell.all_exited_cleanly()


def point_keys(settings: Settings, sides: Sequence[Hand]) -> list[str]:
    return [
        keys.pointer_hand_mode(settings.cell, settings.camera.id, side, mode)
        for side in sides
        for mode in MODES
    ]


async def pump_points(node: Node, key: str, sink: Callable[[PointedPoint], None]) -> None:
    async for item in node.subscribe(key, PointedPoint, Policy.FIFO, maxsize=8192):
        sink(item.msg)
