"""The `[snap]` section of a cell file: hosted strategies, stability, objects, areas, vocabulary.

Gesture selections decide on a posterior over candidates by default (`decision`,
`[snap.posterior]`); `decision = "window"` is the reference's rule: the last 15 pointed points
all within 5 cm of their mean. Detections stale after 1 s, same-id detections within 3 cm merged.
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field, model_validator

from settings.base import BOTH_HANDS, Hand, PointerMode, Section, Vec2
from settings.plugins import PluginSection


class AreaConfig(Section):
    """A place on the table, workplane frame: a rectangle (centre + size) or a polygon."""

    id: str = Field(min_length=1)
    name: str = Field(default="", description="what feedback calls it; default the id")
    center: Vec2 | None = None
    size: Vec2 | None = Field(default=None, description="x, y extents of a rectangle")
    polygon: list[Vec2] = Field(default_factory=list, description="3+ corners, in order")

    @model_validator(mode="after")
    def _shape(self) -> AreaConfig:
        if self.polygon:
            if len(self.polygon) < 3:
                raise ValueError(f"area {self.id}: a polygon needs at least 3 corners")
        elif self.center is None or self.size is None:
            raise ValueError(f"area {self.id}: give center and size, or a polygon")
        elif self.size[0] <= 0 or self.size[1] <= 0:
            raise ValueError(f"area {self.id}: size must be positive")
        return self

    def corners(self) -> list[Vec2]:
        if self.polygon:
            return list(self.polygon)
        assert self.center is not None and self.size is not None
        (cx, cy), (w, h) = self.center, self.size
        return [
            (cx - w / 2, cy - h / 2),
            (cx - w / 2, cy + h / 2),
            (cx + w / 2, cy + h / 2),
            (cx + w / 2, cy - h / 2),
        ]

    def label(self) -> str:
        return self.name or self.id.replace("_", " ")


class StaticObject(Section):
    """An object the cell file declares (no detector): position in the workplane frame."""

    id: str = Field(min_length=1)
    class_name: str = Field(min_length=1)
    group: str | None = None
    position: Vec2


class VocabularyEntry(Section):
    """Words that name something: object ids or groups (kind object) or an area (location).

    Matching ignores case, punctuation and plural endings; the longest phrase wins.
    """

    id: str = Field(min_length=1)
    words: list[str] = Field(min_length=1)
    kind: Literal["object", "location"] = "object"
    targets: list[str] = Field(min_length=1, description="object ids, groups, or one area id")
    name: str = Field(default="", description="how feedback says it; default the first word")

    def label(self) -> str:
        return self.name or self.words[0]


class PosteriorSettings(Section):
    """`[snap.posterior]`: the probabilistic snap's sequential test (snap.decision = "posterior").

    Each default says why it is what it is; the rule itself is in services/snap/posterior.py.
    """

    threshold: float = Field(
        default=0.95,
        gt=0.5,
        lt=1.0,
        description="decide once the best candidate's posterior reaches this: 0.95 means at most "
        "1 in 20 decisions on a calibrated posterior is wrong, about the window rule's rate on "
        "clear layouts; above 0.5 so only one candidate can pass",
    )
    ambiguity_floor: float = Field(
        default=0.25,
        gt=0.0,
        le=0.5,
        description="a runner-up at or above this posterior is ambiguous: odds of 3:1 or closer "
        "do not separate two targets; at most 0.5 (two candidates can both reach it)",
    )
    min_samples: int = Field(
        default=6,
        ge=2,
        description="still points before any decision: one pointer moving-average window (5) "
        "plus one, so a decision never rests on the smoothing filter's transient alone",
    )
    deadline_s: float = Field(
        default=0.8,
        gt=0.0,
        description="still this long without passing the threshold: take the best candidate; "
        "longer than the window rule's 15 points at 30 fps (0.5 s), so an unclear gesture waits "
        "for more evidence than the rule had, and inside the protocols' holds (1.2 s)",
    )
    still_radius_m: float = Field(
        default=0.02,
        gt=0.0,
        description="every point of the still run lies within this of the run's mean: 4x the "
        "few-millimetre tremor and jitter of a held point, below the settling miss (4 cm) so a "
        "hand still homing in does not count as still",
    )
    object_sigma_m: float = Field(
        default=0.003,
        ge=0.0,
        description="an object's position noise per axis: the simulated detector's 2 mm with "
        "margin for a real one",
    )
    fallback_bias_sigma_m: float = Field(
        default=0.0175,
        gt=0.0,
        description="the pointing model's systematic error (isotropic sigma) when points carry "
        "no bias_sigma_m: deixis's 2.2 cm mean radial error on the default scenario is "
        "sigma * sqrt(pi/2), so sigma = 1.75 cm",
    )

    @model_validator(mode="after")
    def _floor_above_rest(self) -> PosteriorSettings:
        if self.ambiguity_floor <= 1.0 - self.threshold:
            raise ValueError(
                f"ambiguity_floor {self.ambiguity_floor:g} must be above 1 - threshold "
                f"({1.0 - self.threshold:g}), or a decided selection could be ambiguous: "
                "raise ambiguity_floor or the threshold"
            )
        return self


def _both_hands() -> list[Hand]:
    return list(BOTH_HANDS)


def _default_areas() -> list[AreaConfig]:
    return [
        AreaConfig(id="left", name="the left side", center=(0.12, 0.45), size=(0.16, 0.16)),
        AreaConfig(id="right", name="the right side", center=(0.68, 0.45), size=(0.16, 0.16)),
        AreaConfig(id="front", name="the front", center=(0.40, 0.09), size=(0.24, 0.12)),
        AreaConfig(id="home", name="the home position", center=(0.68, 0.12), size=(0.14, 0.14)),
    ]


def _default_vocabulary() -> list[VocabularyEntry]:
    def obj(id_: str, words: list[str], targets: list[str]) -> VocabularyEntry:
        return VocabularyEntry(id=id_, words=words, targets=targets)

    def loc(id_: str, words: list[str]) -> VocabularyEntry:
        return VocabularyEntry(id=id_, words=words, kind="location", targets=[id_])

    return [
        obj("small_bolt", ["small bolt", "little bolt", "short bolt"], ["small_bolt"]),
        obj("big_bolt", ["big bolt", "large bolt", "long bolt"], ["big_bolt"]),
        obj("bolt", ["bolt"], ["small_bolt", "big_bolt"]),
        obj("screwdriver", ["screwdriver", "screw driver"], ["screwdriver"]),
        loc("left", ["left", "left side"]),
        loc("right", ["right", "right side"]),
        loc("front", ["front", "front edge"]),
        loc("home", ["home", "home position", "start position"]),
    ]


class SnapSettings(PluginSection):
    """What `deixis run snap` hosts and how its strategies decide; a strategy with settings of
    its own declares them beside its code and reads `[snap.<strategy>]` (see `settings.plugins`)."""

    section_name: ClassVar[str] = "snap"

    strategies: list[str] = Field(
        default_factory=lambda: [
            "gesture-pick",
            "gesture-place",
            "speech-object",
            "speech-location",
        ]
    )
    hands: list[Hand] = Field(default_factory=_both_hands)
    pointer_mode: PointerMode | None = Field(
        default=None,
        description="follow one of pointer.modes (pointer/{cam}/{hand}/{mode}); None: the plain key",
    )
    variant: str | None = Field(
        default=None,
        description="serve under snap/{variant}/{strategy}, so a second instance can share a cell",
    )
    decision: Literal["posterior", "window"] = Field(
        default="posterior",
        description="gesture-pick/place: decide on the posterior over candidates per point "
        "([snap.posterior]); window: the reference's fixed rule (N points within radius_m)",
    )
    posterior: PosteriorSettings = Field(default_factory=PosteriorSettings)
    window: int = Field(default=15, ge=2, description="N: pointed points a selection needs")
    radius_m: float = Field(default=0.05, gt=0, description="all N within this of their mean")
    max_age_s: float = Field(default=0.3, gt=0, description="the newest point must be this fresh")
    max_gap_s: float = Field(default=0.3, gt=0, description="largest gap inside a window")
    lookback_s: float = Field(
        default=1.0, ge=0, description="evidence before a goal that has no `since` may count"
    )
    objects: Literal["detections", "static"] = "detections"
    static_objects: list[StaticObject] = Field(default_factory=list)
    stale_s: float = Field(default=1.0, gt=0, description="detections older than this are gone")
    merge_m: float = Field(default=0.03, ge=0, description="same-id detections this close merge")
    ambiguity_margin_m: float = Field(
        default=0.03, ge=0, description="two nearest closer than this in distance: ambiguous"
    )
    max_object_distance_m: float = Field(
        default=0.12, gt=0, description="nearest object farther than this: not pointing at one"
    )
    max_area_distance_m: float | None = Field(
        default=None, description="nearest area centre farther than this: none (None: any)"
    )
    areas: list[AreaConfig] = Field(default_factory=_default_areas)
    vocabulary: list[VocabularyEntry] = Field(default_factory=_default_vocabulary)
    languages: list[str] = Field(default_factory=lambda: ["en"])
    min_confidence: float = Field(default=0.5, ge=0, le=1)
    transcript_history_s: float = Field(default=15.0, gt=0)
    point_history_s: float = Field(default=5.0, gt=0)
    clock_skew_warn_s: float = Field(
        default=0.020,
        gt=0,
        description="warn when a peer's clock is this far off ours (from its status stamps)",
    )
    clock_window_s: float = Field(
        default=10.0, gt=0, description="status stamps a peer's clock offset is measured over"
    )
    feedback_interval_s: float = Field(default=0.5, gt=0)
    keep_results_s: float = Field(default=60.0, ge=0)

    @model_validator(mode="after")
    def _consistent(self) -> SnapSettings:
        area_ids = [a.id for a in self.areas]
        if len(area_ids) != len(set(area_ids)):
            raise ValueError("snap.areas: ids must be unique")
        for entry in self.vocabulary:
            if entry.kind == "location" and entry.targets[0] not in area_ids:
                raise ValueError(
                    f"snap.vocabulary {entry.id}: location {entry.targets[0]!r} is not an area"
                )
        return self
