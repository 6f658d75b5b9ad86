"""The fusion criterion's rule: one decision from a speech answer and a gesture answer.

Speech names what, the gesture says where: a group or category from speech is resolved by the
gesture (the member nearest the pointed point); a single named target must lie near the
gesture; otherwise they disagree and the operator is asked again. Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from schemas.action import Candidate, SelectionResult
from services.orchestrator import phrases

FUSION = "fusion"


@dataclass(frozen=True)
class Fused:
    result: SelectionResult
    used: list[str]


@dataclass(frozen=True)
class NeedGesture:
    """Speech named a group and nobody pointed: a gesture within the group must decide."""

    group: SelectionResult


@dataclass(frozen=True)
class AskAgain:
    text: str
    reason: str


FusionDecision = Fused | NeedGesture | AskAgain


def _xy(c: Candidate) -> tuple[float, float]:
    return (c.position.x, c.position.y)


def fuse(
    speech: SelectionResult | None, gesture: SelectionResult | None, disagree_m: float
) -> FusionDecision:
    if speech is None and gesture is None:
        return AskAgain(phrases.not_caught(), "no answer")
    if speech is None:
        assert gesture is not None
        if gesture.ambiguous and len(gesture.candidates) >= 2:
            a, b = gesture.candidates[0].name, gesture.candidates[1].name
            if a == b:
                a, b = gesture.candidates[0].id, gesture.candidates[1].id
            return AskAgain(phrases.which_of(a, b), "gesture ambiguous, nothing said")
        return Fused(gesture, [gesture.strategy])
    if gesture is None or gesture.gesture_point is None:
        if speech.kind == "group":
            return NeedGesture(speech)
        return Fused(speech, [speech.strategy])
    used = [speech.strategy, gesture.strategy]
    gx, gy = gesture.gesture_point.x, gesture.gesture_point.y
    if speech.kind == "group":
        ranked = sorted(
            speech.candidates, key=lambda c: (math.hypot(_xy(c)[0] - gx, _xy(c)[1] - gy), c.id)
        )
        if not ranked:
            return AskAgain(phrases.not_caught(), "speech named an empty group")
        best = ranked[0]
        d = math.hypot(_xy(best)[0] - gx, _xy(best)[1] - gy)
        if d > disagree_m:
            return AskAgain(
                phrases.disagree(speech.target_name, gesture.target_name),
                f"nearest {speech.target_name} is {d * 100:.1f} cm from the gesture",
            )
        runner = (
            math.hypot(_xy(ranked[1])[0] - gx, _xy(ranked[1])[1] - gy) if len(ranked) > 1 else None
        )
        result = SelectionResult(
            strategy=FUSION,
            kind="object",
            target_id=best.id,
            target_name=best.name,
            position=best.position,
            gesture_point=gesture.gesture_point,
            spread_m=gesture.spread_m,
            distance_m=d,
            ambiguous=False,
            confidence=1.0 if runner is None or runner <= 0 else max(0.0, 1.0 - d / runner),
            hand=gesture.hand,
            candidates=[c.model_copy(update={"distance_m": None}) for c in ranked],
            evidence_stamp=max(speech.evidence_stamp or 0.0, gesture.evidence_stamp or 0.0),
            stamp=max(speech.stamp, gesture.stamp),
        )
        return Fused(result, used)
    if speech.position is None:
        return AskAgain(phrases.not_caught(), "speech answer without a position")
    d = math.hypot(speech.position.x - gx, speech.position.y - gy)
    if speech.target_id != gesture.target_id and d > disagree_m:
        return AskAgain(
            phrases.disagree(speech.target_name, gesture.target_name),
            f"speech {speech.target_id} is {d * 100:.1f} cm from the gesture "
            f"(at {gesture.target_id})",
        )
    result = speech.model_copy(
        update={
            "strategy": FUSION,
            "gesture_point": gesture.gesture_point,
            "spread_m": gesture.spread_m,
            "distance_m": d,
            "hand": gesture.hand,
            "ambiguous": False,
            "stamp": max(speech.stamp, gesture.stamp),
        }
    )
    return Fused(result, used)
