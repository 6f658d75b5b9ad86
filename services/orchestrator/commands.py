"""Spoken commands: which task a transcript asks for ("pick", "place it there", "give me ...")."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from services.speech.words import tokens
from settings.orchestrator import TaskName


@dataclass(frozen=True, slots=True)
class Command:
    task: TaskName
    verb: str
    text: str


def parse_command(text: str, commands: Mapping[TaskName, Sequence[str]]) -> Command | None:
    """The task whose verb phrase comes first in the text (the longest phrase at a tie)."""
    words = tokens(text)
    best: tuple[int, int, TaskName, str] | None = None
    for task, phrases in commands.items():
        for phrase in phrases:
            want = tokens(phrase)
            n = len(want)
            if n == 0:
                continue
            for i in range(len(words) - n + 1):
                if words[i : i + n] == want:
                    key = (i, -n, task, phrase)
                    if best is None or key[:2] < best[:2]:
                        best = key
                    break
    if best is None:
        return None
    return Command(best[2], best[3], text)
