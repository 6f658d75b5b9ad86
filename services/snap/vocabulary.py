"""Words to things: a transcript matched against the cell's vocabulary.

Case, punctuation and plural endings are ignored; overlapping phrases resolve to the longest,
so "the small bolts" names the small bolts, not every bolt.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from services.snap.base import TargetObject
from services.speech.words import tokens
from settings.snap import VocabularyEntry


@dataclass(frozen=True, slots=True)
class Match:
    entry: VocabularyEntry
    start: int
    end: int  # token span [start, end)


class Vocabulary:
    """The cell's entries of one kind (objects or locations), ready to match."""

    def __init__(self, entries: Sequence[VocabularyEntry], kind: str) -> None:
        self.entries = [e for e in entries if e.kind == kind]
        self._phrases = sorted(
            ((tuple(tokens(w)), e) for e in self.entries for w in e.words if tokens(w)),
            key=lambda pe: -len(pe[0]),
        )

    def match(self, text: str) -> list[Match]:
        """Non-overlapping matches, longest phrases first, returned in text order."""
        words = tokens(text)
        taken = [False] * len(words)
        found: list[Match] = []
        for phrase, entry in self._phrases:
            n = len(phrase)
            for i in range(len(words) - n + 1):
                if tuple(words[i : i + n]) == phrase and not any(taken[i : i + n]):
                    found.append(Match(entry, i, i + n))
                    for k in range(i, i + n):
                        taken[k] = True
        found.sort(key=lambda m: m.start)
        return found

    def by_id(self, entry_id: str) -> VocabularyEntry | None:
        return next((e for e in self.entries if e.id == entry_id), None)


def members(objects: Sequence[TargetObject], targets: Sequence[str]) -> list[TargetObject]:
    """The objects a list of ids and groups names."""
    wanted = set(targets)
    return [o for o in objects if o.id in wanted or (o.group is not None and o.group in wanted)]


def group_members(
    objects: Sequence[TargetObject], group: str, vocabulary: Vocabulary
) -> list[TargetObject]:
    """A goal's group: a detection group, an object id, or a vocabulary entry's targets."""
    direct = members(objects, [group])
    if direct:
        return direct
    entry = vocabulary.by_id(group)
    return members(objects, entry.targets) if entry is not None else []
