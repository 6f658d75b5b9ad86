"""Which transcripts count as speech: final, not empty, in a language we understand, confident.

Both the snap service and the orchestrator ignore the others and count them by reason.
"""

from __future__ import annotations

from collections.abc import Sequence

from schemas.interaction import Transcript
from services.speech.words import tokens

IGNORE_REASONS = ("not_final", "empty", "other_language", "low_confidence")


class TranscriptGate:
    def __init__(self, languages: Sequence[str], min_confidence: float) -> None:
        self.languages = {lang.lower().split("-")[0] for lang in languages}
        self.min_confidence = min_confidence

    def reason_to_ignore(self, t: Transcript) -> str | None:
        """None when the transcript counts, else one of IGNORE_REASONS."""
        if not t.is_final:
            return "not_final"
        if not tokens(t.text):
            return "empty"
        if t.language.lower().split("-")[0] not in self.languages:
            return "other_language"
        if t.confidence < self.min_confidence:
            return "low_confidence"
        return None
