"""Words to things: case, punctuation, plurals ignored; the longest phrase wins."""

from __future__ import annotations

from schemas.interaction import Transcript
from services.snap.vocabulary import Vocabulary
from services.speech.gate import TranscriptGate
from services.speech.words import singular, tokens
from settings.snap import SnapSettings


def test_tokens_ignore_case_punctuation_and_plurals() -> None:
    assert tokens("Pick the SMALL bolts, please!") == ["pick", "the", "small", "bolt", "please"]
    assert [singular(w) for w in ("boxes", "assemblies", "glass", "bus", "screwdrivers")] == [
        "box",
        "assembly",
        "glass",
        "bus",
        "screwdriver",
    ]


def test_longest_phrase_wins_and_matches_are_in_text_order() -> None:
    vocab = Vocabulary(SnapSettings().vocabulary, "object")
    assert [m.entry.id for m in vocab.match("pick the small bolt")] == ["small_bolt"]
    assert [m.entry.id for m in vocab.match("a bolt")] == ["bolt"]
    assert [m.entry.id for m in vocab.match("the Screw-Driver and the big bolts")] == [
        "screwdriver",
        "big_bolt",
    ]
    assert vocab.match("pick") == []


def test_locations_are_their_own_vocabulary() -> None:
    s = SnapSettings()
    assert [m.entry.id for m in Vocabulary(s.vocabulary, "location").match("put it LEFT")] == [
        "left"
    ]
    assert Vocabulary(s.vocabulary, "object").match("put it left") == []


def test_the_gate_ignores_partial_empty_foreign_and_unsure_transcripts() -> None:
    gate = TranscriptGate(["en"], 0.5)

    def t(**kw: object) -> Transcript:
        fields: dict[str, object] = {"text": "pick the bolt", "stamp": 1.0}
        fields.update(kw)
        return Transcript.model_validate(fields)

    assert gate.reason_to_ignore(t()) is None
    assert gate.reason_to_ignore(t(language="en-GB")) is None
    assert gate.reason_to_ignore(t(is_final=False)) == "not_final"
    assert gate.reason_to_ignore(t(text="  ...  ")) == "empty"
    assert gate.reason_to_ignore(t(language="fi", text="poimi pultti")) == "other_language"
    assert gate.reason_to_ignore(t(confidence=0.2)) == "low_confidence"
