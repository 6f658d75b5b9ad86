"""Areas of the table (workplane polygons): which one contains a point, which centre is nearest."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from settings.snap import AreaConfig

XY = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Area:
    id: str
    name: str
    corners: tuple[XY, ...]
    center: XY

    @classmethod
    def of(cls, config: AreaConfig) -> Area:
        corners = tuple(config.corners())
        center = config.center if config.center is not None else centroid(corners)
        return cls(config.id, config.label(), corners, center)

    def contains(self, x: float, y: float) -> bool:
        return contains(self.corners, x, y)

    def distance_to_center(self, x: float, y: float) -> float:
        return math.hypot(self.center[0] - x, self.center[1] - y)


def contains(polygon: Sequence[XY], x: float, y: float) -> bool:
    """Even-odd ray casting; points on an edge may fall either way."""
    inside = False
    n = len(polygon)
    for i in range(n):
        x0, y0 = polygon[i]
        x1, y1 = polygon[(i + 1) % n]
        if (y0 > y) != (y1 > y):
            at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            if x < at:
                inside = not inside
    return inside


def centroid(polygon: Sequence[XY]) -> XY:
    """Area centroid of a simple polygon (vertex mean when it is degenerate)."""
    a = cx = cy = 0.0
    n = len(polygon)
    for i in range(n):
        x0, y0 = polygon[i]
        x1, y1 = polygon[(i + 1) % n]
        cross = x0 * y1 - x1 * y0
        a += cross
        cx += (x0 + x1) * cross
        cy += (y0 + y1) * cross
    if abs(a) < 1e-12:
        return (sum(p[0] for p in polygon) / n, sum(p[1] for p in polygon) / n)
    return (cx / (3.0 * a), cy / (3.0 * a))


def areas_of(configs: Sequence[AreaConfig]) -> list[Area]:
    return [Area.of(c) for c in configs]
