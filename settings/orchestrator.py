"""The `[orchestrator]` section: which strategies a task races, the criterion, hand-over, words."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from settings.base import Section

TaskName = Literal["pick", "place", "give"]
Criterion = Literal["speed", "fusion"]


def _strategies() -> dict[TaskName, list[str]]:
    return {
        "pick": ["speech-object", "gesture-pick"],
        "place": ["speech-location", "gesture-place"],
        "give": ["speech-object", "gesture-pick"],
    }


def _criteria() -> dict[TaskName, Criterion]:
    return {"pick": "speed", "place": "speed", "give": "speed"}


def _commands() -> dict[TaskName, list[str]]:
    return {
        "pick": ["pick", "pick up", "grab", "take"],
        "place": ["place", "put", "drop", "put down"],
        "give": ["give", "hand me", "bring", "pass"],
    }


class OrchestratorSettings(Section):
    """How tasks are decided. Times in seconds, distances in metres (workplane)."""

    criterion: dict[TaskName, Criterion] = Field(default_factory=_criteria)
    strategies: dict[TaskName, list[str]] = Field(default_factory=_strategies)
    group_strategy: str = Field(
        default="gesture-pick", description="started within a group a speech answer named"
    )
    timeout_s: float = Field(default=10.0, gt=0, description="tasks started by speech")
    lookback_s: float = Field(
        default=1.0, ge=0, description="pointing this long before the command counts"
    )
    cancel_wait_s: float = Field(default=2.0, gt=0, description="bound on waiting for CANCELED")
    on_lost: Literal["abort", "continue"] = Field(
        default="abort", description="a strategy server vanished mid-goal: end the task or go on"
    )
    fusion_window_s: float = Field(
        default=1.5, gt=0, description="answers gathered after the first"
    )
    fusion_disagree_m: float = Field(
        default=0.08, gt=0, description="speech and gesture farther apart than this disagree"
    )
    fusion_rounds: int = Field(default=3, ge=1, description="times to ask again before giving up")
    max_selection_age_s: float = Field(
        default=2.0, gt=0, description="never command from a selection older than this"
    )
    commands: dict[TaskName, list[str]] = Field(default_factory=_commands)
    languages: list[str] = Field(default_factory=lambda: ["en"])
    min_confidence: float = Field(default=0.5, ge=0, le=1)
    handover: Literal["wrist", "location"] = "wrist"
    handover_location: tuple[float, float, float] = Field(
        default=(0.40, 0.75, 0.20), description="workplane; also the fallback for a lost hand"
    )
    handover_hand: Literal["any", "left", "right"] = "any"
    wrist_max_age_s: float = Field(default=1.0, gt=0)
    feedback_interval_s: float = Field(default=0.5, gt=0)
    confirm_words: list[str] = Field(
        default_factory=lambda: ["yes", "yeah", "yep", "correct", "exactly", "that's it"],
        description="a transcript starting with one confirms the last pick for the pointer's "
        "online correction (pointer.online_correction.sources has speech)",
    )
    confirm_window_s: float = Field(
        default=5.0, gt=0, description="how long after a pick command a yes confirms it"
    )
    keep_results_s: float = Field(default=120.0, ge=0)
