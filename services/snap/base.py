"""The one interface every strategy implements: evidence in, a decision out. No I/O here.

The service keeps the evidence (pointed points, objects, transcripts) and asks the goal's
strategy to decide whenever something new arrived; the strategy never waits or publishes.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

from schemas.action import Candidate, SelectionGoal, SelectionResult
from schemas.base import WORKPLANE_FRAME, Point3
from schemas.interaction import Transcript
from settings.base import Section
from settings.snap import SnapSettings


@dataclass(frozen=True, slots=True)
class PointSample:
    """One valid pointed point of one hand, workplane frame, stamped with its frame's time.

    `cov` is the point's workplane covariance (xx, xy, yy; m²) and `bias_sigma_m` the systematic
    part included in it, as the pointer sent them (PointedPoint 3); None when it sent none.
    """

    stamp: float
    x: float
    y: float
    z: float = 0.0
    cov: tuple[float, float, float] | None = None
    bias_sigma_m: float | None = None


@dataclass(frozen=True, slots=True)
class TargetObject:
    """An object a gesture or a word may select, workplane frame."""

    id: str
    name: str
    group: str | None
    x: float
    y: float
    z: float = 0.0
    stamp: float = 0.0

    def point(self) -> Point3:
        return Point3(frame=WORKPLANE_FRAME, x=self.x, y=self.y, z=self.z)

    def distance_xy(self, x: float, y: float) -> float:
        return math.hypot(self.x - x, self.y - y)

    def candidate(self, distance: float | None = None) -> Candidate:
        return Candidate(
            id=self.id, name=self.name, group=self.group, position=self.point(), distance_m=distance
        )


@dataclass(frozen=True)
class Evidence:
    """Everything a strategy may use, already restricted to what is recent enough."""

    now: float
    since: float
    points: Mapping[str, Sequence[PointSample]] = field(default_factory=dict)
    objects: Sequence[TargetObject] = ()
    objects_note: str = ""
    transcripts: Sequence[Transcript] = ()


@dataclass(frozen=True)
class Selected:
    result: SelectionResult


@dataclass(frozen=True)
class Waiting:
    """Not yet: `text` says what is missing; it becomes the goal's feedback."""

    text: str
    samples: int = 0
    spread_m: float | None = None


@dataclass(frozen=True)
class Failed:
    """Never going to work for this goal (e.g. a group nobody has heard of)."""

    reason: str


Decision = Selected | Waiting | Failed


class Strategy(ABC):
    """One selection strategy for one goal. `needs` tells the service which evidence to keep."""

    name: ClassVar[str]
    needs: ClassVar[frozenset[str]]  # of "points", "objects", "transcripts"
    #: Its own `[snap.<name>]` table, declared beside the strategy (None: it has none).
    settings_class: ClassVar[type[Section] | None] = None

    def __init__(self, goal: SelectionGoal, settings: SnapSettings) -> None:
        self.goal = goal
        self.settings = settings
        cls = type(self).settings_class
        #: The strategy's own table, validated (None when it declares none).
        self.own: Section | None = (
            settings.plugin_settings(type(self), cls) if cls is not None else None
        )

    @abstractmethod
    def decide(self, evidence: Evidence) -> Decision:
        """Pure: the same evidence gives the same decision."""
