"""The posterior decision across hands: each hand's still run weighed, the deciding hand chosen.

A strategy gives `score(run)`: the candidates weighed for that run (`Weighed`), or the reason the run
points at none (a gate such as `max_object_distance_m`). The service re-asks the strategy on
every new point, so `judge` runs once per sample: a sequential test.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from services.snap.base import Evidence, PointSample, Waiting
from services.snap.pointing import contiguous_tail
from services.snap.posterior import Judgement, Kind, StillRun, Weighed, judge, still_run
from settings.snap import SnapSettings

Score = Callable[[StillRun], "Weighed | str"]


@dataclass(frozen=True)
class Chosen:
    """The hand whose still run decided, and how."""

    hand: str
    run: StillRun
    judgement: Judgement

    @property
    def kind(self) -> Kind:
        assert self.judgement.kind is not None
        return self.judgement.kind


@dataclass(frozen=True)
class _Hand:
    rank: tuple[float, ...]  # smaller is better
    outcome: Chosen | Waiting


def _pct(p: float) -> str:
    return f"{100.0 * p:.0f}%"


def decide_posterior(
    evidence: Evidence,
    settings: SnapSettings,
    score: Score,
    name: Callable[[int], str],
    allow_ambiguous: bool,
) -> Chosen | Waiting:
    """The decided hand (a posterior decision before a deadline one, then the surer), else
    the Waiting of the hand closest to deciding. `name(i)` names candidate i in feedback."""
    best: _Hand | None = None
    for hand, samples in evidence.points.items():
        if not samples:
            continue
        h = _one_hand(evidence.now, hand, samples, settings, score, name, allow_ambiguous)
        if best is None or h.rank < best.rank:
            best = h
    if best is None:
        return Waiting("no pointing seen yet")
    return best.outcome


def _one_hand(
    now: float,
    hand: str,
    samples: Sequence[PointSample],
    s: SnapSettings,
    score: Score,
    name: Callable[[int], str],
    allow_ambiguous: bool,
) -> _Hand:
    p = s.posterior
    age = now - samples[-1].stamp
    if age > s.max_age_s:
        return _Hand((5, -samples[-1].stamp), Waiting(f"no pointing for {age:.1f} s"))
    run = still_run(
        contiguous_tail(samples, s.max_gap_s), p.still_radius_m, p.fallback_bias_sigma_m
    )
    assert run is not None
    if run.n < p.min_samples:
        text = f"pointing not stable yet: still for {run.n} of {p.min_samples} samples"
        return _Hand((4, -run.n), Waiting(text, run.n, run.spread_m))
    scored = score(run)
    if isinstance(scored, str):
        return _Hand((3, -run.n), Waiting(scored, run.n, run.spread_m))
    j = judge(
        run,
        scored,
        threshold=p.threshold,
        ambiguity_floor=p.ambiguity_floor,
        min_samples=p.min_samples,
        deadline_s=p.deadline_s,
    )
    first = j.order[0]
    if j.kind is None:
        left = max(0.0, p.deadline_s - run.duration_s)
        text = (
            f"deciding: {name(first)} {_pct(j.best)} after {run.n} samples "
            f"(needs {_pct(p.threshold)}; deadline in {left:.2f} s)"
        )
        return _Hand((2, -j.best), Waiting(text, run.n, run.spread_m))
    if j.ambiguous and not allow_ambiguous:
        second = j.order[1]
        text = (
            f"ambiguous: {name(first)} {_pct(j.best)} or {name(second)} "
            f"{_pct(float(j.sure[second]))} after {run.n} samples"
        )
        return _Hand((1, -j.best), Waiting(text, run.n, run.spread_m))
    return _Hand((0, 0 if j.kind == "posterior" else 1, -j.best), Chosen(hand, run, j))
