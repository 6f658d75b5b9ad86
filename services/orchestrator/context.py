"""What a selection flow works with, and what it hands back (or why it could not)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from schemas.action import SelectionFeedback, SelectionGoal, SelectionResult
from services.orchestrator.race import Strategies
from settings.orchestrator import OrchestratorSettings, TaskName


class SelectionFailed(Exception):
    """The task cannot select: `reason` for the result, `say` for the operator."""

    def __init__(self, reason: str, say: str) -> None:
        super().__init__(reason)
        self.reason = reason
        self.say = say


@dataclass(frozen=True)
class Selection:
    result: SelectionResult
    used: list[str]  # strategies whose answers the decision rests on


@dataclass
class TaskContext:
    """One running task: its evidence window, deadline, and how to talk to the operator."""

    goal_id: str
    task: TaskName
    since: float
    deadline: float  # time.monotonic()
    settings: OrchestratorSettings
    strategies: Strategies
    feedback: Callable[[str, str], None]  # (stage, text)
    say: Callable[[str], None]
    text: str | None = None
    last_feedback: dict[str, str] = field(default_factory=dict)  # strategy -> its last text
    _sent: dict[str, float] = field(default_factory=dict)

    def remaining(self) -> float:
        return self.deadline - time.monotonic()

    def goal(self, **extra: object) -> SelectionGoal:
        """A selection goal for this task, bounded by the task's own deadline."""
        fields: dict[str, object] = {
            "task": self.task,
            "since": self.since,
            "timeout_s": max(self.remaining() + 1.0, 0.1),
            "text": self.text,
        }
        fields.update(extra)
        return SelectionGoal.model_validate(fields)

    def strategy_feedback(self, name: str, fb: SelectionFeedback) -> None:
        """Forward a strategy's feedback, at most every feedback_interval_s per strategy."""
        self.last_feedback[name] = fb.text
        now = time.monotonic()
        if now - self._sent.get(name, 0.0) >= self.settings.feedback_interval_s:
            self._sent[name] = now
            self.feedback("selecting", f"{name}: {fb.text}")

    def missing(self) -> str:
        """What the strategies were still waiting for, for a timeout's reason."""
        if not self.last_feedback:
            return "no strategy reported progress"
        return "; ".join(f"{n}: {t}" for n, t in sorted(self.last_feedback.items()))
