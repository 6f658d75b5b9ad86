"""Pure parts of the pick and place protocols (thesis 4.2): layouts, argument checks, judging
one selection, and the per-side / per-size summaries. No I/O, so every rule is unit-tested.

Positions are in the workplane frame (metres, origin at marker 100, x toward 103, y toward 101).
Keys of the summaries are lengths in centimetres as text ("40", "2.5"), as the JSON contract has.
"""

from __future__ import annotations

import math
import statistics
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

XY = tuple[float, float]

#: The reference's four bolts, in the order the operator points at them (consecutive differ).
BOLTS: tuple[str, ...] = ("B1", "B2", "B3", "B4")
#: Largest number of place areas per size (thesis: "several places on the table").
MAX_PLACES = 5
#: Most selections per target one run takes (a sanity bound on typos such as 1000 for 10).
MAX_SELECTIONS = 200
#: Bolts and areas keep this far inside the board's marker-centre rectangle.
BOARD_CLEARANCE_M = 0.03
#: Reasons kept per failure kind and mode, so a report shows what the servers said.
REASON_EXAMPLES = 3


def cm_key(length_m: float) -> str:
    """`0.4` -> "40", `0.025` -> "2.5": the JSON key of a side or an area size."""
    return f"{round(length_m * 100.0, 3):g}"


def parse_lengths_cm(text: str, option: str, *, upper_cm: float) -> list[float]:
    """`"40,30,2"` (centimetres) -> metres; a message that says what to fix otherwise."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise ValueError(f"{option}: give at least one length in cm, e.g. {option} 40,10,2")
    out: list[float] = []
    for item in items:
        try:
            value = float(item)
        except ValueError:
            raise ValueError(f"{option}: {item!r} is not a number of centimetres") from None
        if not math.isfinite(value) or value <= 0.0:
            raise ValueError(f"{option}: {item} cm must be a positive length")
        if value > upper_cm:
            raise ValueError(f"{option}: {item} cm is larger than the {upper_cm:g} cm that fit")
        out.append(value / 100.0)
    keys = [cm_key(v) for v in out]
    dupes = sorted({k for k in keys if keys.count(k) > 1}, key=float)
    if dupes:
        raise ValueError(f"{option}: {', '.join(dupes)} cm given more than once")
    return out


def check_count(value: int, option: str, low: int, high: int) -> int:
    if not low <= value <= high:
        raise ValueError(f"{option}: {value} is out of range, give {low}..{high}")
    return value


def check_hold(hold_s: float | None) -> None:
    """`--hold S`, when given: a gesture holds for 0..30 s."""
    if hold_s is not None and not 0.0 < hold_s <= 30.0:
        raise ValueError(f"--hold: {hold_s} s is out of range, give 0..30 s")


# --- layouts ------------------------------------------------------------------------------------


def board_centre(width_m: float, height_m: float) -> XY:
    return (width_m / 2.0, height_m / 2.0)


def bolt_square(side_m: float, centre: XY) -> dict[str, XY]:
    """B1..B4 on the corners of a square of side `side_m` around `centre`, in pointing order:
    front-left, front-right, back-right, back-left (front = small y, near the camera)."""
    h = side_m / 2.0
    cx, cy = centre
    corners = [(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h)]
    return dict(zip(BOLTS, (_tidy(c) for c in corners), strict=True))


def _tidy(point: XY) -> XY:
    """Micrometre-rounded, so 0.3 + 0.15 is written 0.45 (positions are configuration)."""
    return (round(point[0], 6), round(point[1], 6))


def max_side_m(width_m: float, height_m: float, clearance_m: float = BOARD_CLEARANCE_M) -> float:
    """The largest square around the board centre whose corners keep `clearance_m` inside."""
    return min(width_m, height_m) - 2.0 * clearance_m


def place_centres(count: int, width_m: float, height_m: float) -> list[XY]:
    """Up to five places spread over the board: one in the middle, then the four quadrants'
    centres, chosen so every count spreads out (2: a diagonal, 3: a diagonal and the middle)."""
    check_count(count, "--places", 1, MAX_PLACES)
    w, h = width_m, height_m
    middle = (0.50 * w, 0.50 * h)
    front_left, front_right = (0.225 * w, 0.25 * h), (0.775 * w, 0.25 * h)
    back_left, back_right = (0.225 * w, 0.75 * h), (0.775 * w, 0.75 * h)
    layouts = {
        1: [middle],
        2: [front_left, back_right],
        3: [front_left, middle, back_right],
        4: [front_left, front_right, back_right, back_left],
        5: [front_left, front_right, middle, back_right, back_left],
    }
    return [_tidy(p) for p in layouts[count]]


@dataclass(frozen=True, slots=True)
class SquareArea:
    """An axis-aligned square area of the place protocol, workplane frame."""

    id: str
    centre: XY
    side_m: float

    def units(self, point: XY) -> XY:
        """The point's offset from the centre in area units (offset / side), per axis."""
        return (
            (point[0] - self.centre[0]) / self.side_m,
            (point[1] - self.centre[1]) / self.side_m,
        )

    def contains(self, point: XY) -> bool:
        ux, uy = self.units(point)
        return abs(ux) <= 0.5 and abs(uy) <= 0.5


def place_areas(
    side_m: float,
    count: int,
    width_m: float,
    height_m: float,
    clearance_m: float = BOARD_CLEARANCE_M,
) -> list[SquareArea]:
    """A1..Ak: `count` squares of side `side_m` at `place_centres`; they must fit on the board
    and must not overlap (a point in two areas could not be judged)."""
    areas = [
        SquareArea(f"A{i + 1}", c, side_m)
        for i, c in enumerate(place_centres(count, width_m, height_m))
    ]
    size = f"{cm_key(side_m)} cm"
    h = side_m / 2.0
    for a in areas:
        x, y = a.centre
        if (
            x - h < clearance_m
            or y - h < clearance_m
            or x + h > width_m - clearance_m
            or y + h > height_m - clearance_m
        ):
            raise ValueError(f"--sizes: {size} areas do not fit on the board at {count} places")
    for i, a in enumerate(areas):
        for b in areas[:i]:
            if abs(a.centre[0] - b.centre[0]) < side_m and abs(a.centre[1] - b.centre[1]) < side_m:
                raise ValueError(
                    f"--sizes: {size} areas at {count} places overlap ({a.id} and {b.id}); "
                    "give smaller sizes or fewer --places"
                )
    return areas


# --- one selection ------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Outcome:
    """What one mode's server answered for one gesture (status from the action protocol)."""

    mode: str
    key: str  # side or area size, cm_key
    target: str  # the bolt or area aimed at (simulation truth)
    status: str  # SUCCEEDED, ABORTED, REJECTED, LOST, CANCELED, NO_ANSWER or NO_RESULT
    reason: str = ""
    selected: str | None = None
    gesture_point: XY | None = None  # the stable mean the server selected with, workplane
    ambiguous: bool = False
    time_to_select_s: float | None = None  # from the gesture's raise start to the answer
    decision: str | None = None  # SelectionResult.decision: window, posterior, deadline, other

    def as_dict(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "key": self.key,
            "target": self.target,
            "status": self.status,
            "reason": self.reason,
            "selected": self.selected,
            "gesture_point": None if self.gesture_point is None else list(self.gesture_point),
            "ambiguous": self.ambiguous,
            "time_to_select_s": self.time_to_select_s,
            "decision": self.decision,
        }


def failure_kind(status: str, reason: str) -> str:
    """A short, countable name for why a goal did not answer (the reason text stays beside it)."""
    if status == "REJECTED":
        return "rejected"
    if status == "LOST":
        return "lost"
    if status == "CANCELED":
        return "canceled"
    if status == "NO_ANSWER":
        return "no_answer"
    if status != "ABORTED":
        return status.lower()
    text = reason.lower()
    if not text.startswith("timed out"):
        return "aborted"
    waiting = text.split(":", 1)[1] if ":" in text else ""
    for needle, kind in (
        ("ambiguous", "timeout_ambiguous"),
        ("deciding", "timeout_undecided"),
        ("not pointing at", "timeout_no_target"),
        ("no pointing", "timeout_no_pointing"),
        ("not stable", "timeout_unstable"),
        ("samples", "timeout_few_samples"),
        ("no objects", "timeout_no_objects"),
    ):
        if needle in waiting:
            return kind
    return "timeout"


def judge_pick(outcome: Outcome) -> str | None:
    """None when the bolt aimed at was picked, else the failure kind."""
    if outcome.status != "SUCCEEDED":
        return failure_kind(outcome.status, outcome.reason)
    return None if outcome.selected == outcome.target else "wrong_target"


def judge_place(outcome: Outcome, areas: Mapping[str, SquareArea]) -> str | None:
    """None when the aimed area was selected and the gestured point lies inside it."""
    if outcome.status != "SUCCEEDED":
        return failure_kind(outcome.status, outcome.reason)
    if outcome.selected != outcome.target:
        return "wrong_area"
    if outcome.gesture_point is None or not areas[outcome.target].contains(outcome.gesture_point):
        return "outside_area"
    return None


# --- summaries ----------------------------------------------------------------------------------


def _rate(successes: int, attempts: int) -> float:
    return successes / attempts if attempts else math.nan


def _median(values: Sequence[float]) -> float:
    return float(statistics.median(values)) if values else math.nan


def _mean(values: Sequence[float]) -> float:
    return float(statistics.fmean(values)) if values else math.nan


def _quantile(values: Sequence[float], q: float) -> float:
    """Linear-interpolated quantile (numpy's default), NaN when empty."""
    if not values:
        return math.nan
    xs = sorted(values)
    at = q * (len(xs) - 1)
    lo = math.floor(at)
    hi = min(lo + 1, len(xs) - 1)
    return float(xs[lo] + (xs[hi] - xs[lo]) * (at - lo))


def time_distribution(rows: Sequence[Outcome]) -> dict[str, float | int]:
    """Time to select of the answered gestures: median, p10, p90 and how many."""
    times = [o.time_to_select_s for o in rows if o.time_to_select_s is not None]
    return {
        "median": _median(times),
        "p10": _quantile(times, 0.10),
        "p90": _quantile(times, 0.90),
        "n": len(times),
    }


#: Verdicts that are a wrong answer (not a missing one, nor a right area with the point outside).
WRONG = ("wrong_target", "wrong_area")


def selection_summary(rows: Sequence[Outcome], verdicts: Sequence[str | None]) -> dict[str, Any]:
    """Speed and errors of one mode's selections: the time-to-select distribution, the
    wrong-selection rate (wrong answers / gestures) and the decisions by kind."""
    wrong = sum(v in WRONG for v in verdicts)
    kinds = Counter(o.decision or "none" for o in rows if o.status == "SUCCEEDED")
    return {
        "time_to_select_s": time_distribution(rows),
        "gestures": len(rows),
        "wrong_selections": wrong,
        "wrong_selection_rate": _rate(wrong, len(rows)),
        "decisions": dict(sorted(kinds.items())),
    }


def _group(outcomes: Iterable[Outcome], mode: str, key: str) -> list[Outcome]:
    return [o for o in outcomes if o.mode == mode and o.key == key]


def explain(outcome: Outcome, verdict: str) -> str:
    """What went wrong with an answered selection, for the report's example reasons."""
    if verdict == "outside_area":
        p = outcome.gesture_point
        where = "no gestured point" if p is None else f"gestured point ({p[0]:.3f}, {p[1]:.3f}) m"
        return f"{outcome.selected} selected by its nearest centre, {where} outside it"
    return f"selected {outcome.selected} instead of {outcome.target}"


def _common(rows: Sequence[Outcome], verdicts: Sequence[str | None]) -> dict[str, Any]:
    """Counts, rate, failures by kind (with example reasons), ambiguity and time to select."""
    successes = sum(v is None for v in verdicts)
    kinds = Counter(v for v in verdicts if v is not None)
    examples: dict[str, list[str]] = {}
    for row, verdict in zip(rows, verdicts, strict=True):
        if verdict is None:
            continue
        text = row.reason or explain(row, verdict)
        seen = examples.setdefault(verdict, [])
        if text not in seen and len(seen) < REASON_EXAMPLES:
            seen.append(text)
    times = [o.time_to_select_s for o in rows if o.time_to_select_s is not None]
    return {
        "selections": len(rows),
        "successes": successes,
        "success_rate": _rate(successes, len(rows)),
        "failures": dict(sorted(kinds.items())),
        "reasons": examples,
        "answered": sum(o.status == "SUCCEEDED" for o in rows),
        "ambiguous": sum(o.ambiguous for o in rows),
        "time_to_select_median_s": _median(times),
        **selection_summary(rows, verdicts),
    }


def _by_target(rows: Sequence[Outcome], verdicts: Sequence[str | None]) -> dict[str, float]:
    targets = sorted({o.target for o in rows})
    out = {}
    for t in targets:
        mine = [v for o, v in zip(rows, verdicts, strict=True) if o.target == t]
        out[t] = _rate(sum(v is None for v in mine), len(mine))
    return out


#: Per-key statistics that the mode summary lifts to its top level ({stat: {key: value}}).
_LIFTED = (
    "success_rate",
    "selections",
    "successes",
    "failures",
    "ambiguous",
    "time_to_select_median_s",
    "wrong_selection_rate",
)


def _lift(
    per_key: dict[str, dict[str, Any]],
    extra: Sequence[str] = (),
    overall: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """`{"40": {"success_rate": 1.0, ...}}` -> `{"success_rate": {"40": 1.0}, ...}`; `overall`
    (the mode's selection summary over every key) goes in as `selection`."""
    out: dict[str, Any] = {
        stat: {k: v[stat] for k, v in per_key.items()} for stat in (*_LIFTED, *extra)
    }
    out["per_key"] = per_key
    if overall is not None:
        out["selection"] = overall
    return out


def summarise_pick(
    outcomes: Sequence[Outcome], keys: Sequence[str], modes: Sequence[str]
) -> dict[str, dict[str, Any]]:
    """Per mode: success rate per side (and counts, failures, per bolt) in side order."""
    out: dict[str, dict[str, Any]] = {}
    for mode in modes:
        per_key: dict[str, dict[str, Any]] = {}
        all_rows: list[Outcome] = []
        all_verdicts: list[str | None] = []
        for key in keys:
            rows = _group(outcomes, mode, key)
            verdicts = [judge_pick(o) for o in rows]
            stats = _common(rows, verdicts)
            stats["per_bolt"] = _by_target(rows, verdicts)
            per_key[key] = stats
            all_rows += rows
            all_verdicts += verdicts
        out[mode] = _lift(per_key, overall=selection_summary(all_rows, all_verdicts))
    return out


def summarise_place(
    outcomes: Sequence[Outcome],
    areas: Mapping[str, Sequence[SquareArea]],
    modes: Sequence[str],
) -> dict[str, dict[str, Any]]:
    """Per mode and area size: success rate, and the gestured point's offset from the aimed
    area's centre in area units (|offset| / side; mean and median over answered selections)."""
    out: dict[str, dict[str, Any]] = {}
    for mode in modes:
        per_key: dict[str, dict[str, Any]] = {}
        all_rows: list[Outcome] = []
        all_verdicts: list[str | None] = []
        for key, layout in areas.items():
            by_id = {a.id: a for a in layout}
            rows = _group(outcomes, mode, key)
            verdicts = [judge_place(o, by_id) for o in rows]
            all_rows += rows
            all_verdicts += verdicts
            stats = _common(rows, verdicts)
            offsets = [
                math.hypot(*by_id[o.target].units(o.gesture_point))
                for o in rows
                if o.gesture_point is not None
            ]
            stats["offset_mean"] = _mean(offsets)
            stats["offset_median"] = _median(offsets)
            stats["offset_n"] = len(offsets)
            stats["per_area"] = _by_target(rows, verdicts)
            per_key[key] = stats
        out[mode] = _lift(
            per_key,
            ("offset_mean", "offset_median"),
            overall=selection_summary(all_rows, all_verdicts),
        )
    return out


def offset_units(outcomes: Iterable[Outcome], areas: Mapping[str, SquareArea]) -> list[XY]:
    """Gestured points relative to their aimed area, in area units (for the scatter plot)."""
    return [
        areas[o.target].units(o.gesture_point)
        for o in outcomes
        if o.gesture_point is not None and o.target in areas
    ]
