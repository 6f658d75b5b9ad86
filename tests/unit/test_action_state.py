"""The server goal state machine and the sim's scripted speech timeline."""

from __future__ import annotations

import pytest

from schemas.action import GoalState as S
from services.runtime.actions import InvalidTransition, advance, is_terminal
from services.sim.senses import DetectionTimeline, SpeechTimeline
from settings.sim import ScriptConfig, ScriptStep, SimConfig


def test_allowed_transitions() -> None:
    assert advance(S.ACCEPTED, S.EXECUTING) is S.EXECUTING
    assert advance(S.EXECUTING, S.CANCELING) is S.CANCELING
    assert advance(S.CANCELING, S.CANCELED) is S.CANCELED
    assert advance(S.CANCELING, S.SUCCEEDED) is S.SUCCEEDED
    for terminal in (S.SUCCEEDED, S.CANCELED, S.ABORTED):
        assert is_terminal(terminal)
        with pytest.raises(InvalidTransition):
            advance(terminal, S.EXECUTING)
    with pytest.raises(InvalidTransition):
        advance(S.EXECUTING, S.CANCELED)  # only through CANCELING
    assert is_terminal(S.REJECTED) and is_terminal(S.LOST) and not is_terminal(S.CANCELING)


def test_speech_is_timed_with_the_gesture_and_loops() -> None:
    cfg = SimConfig(
        script=ScriptConfig(
            steps=[ScriptStep(target="T1"), ScriptStep(target="bolt_b1", say="pick")], loop=True
        )
    )
    tl = SpeechTimeline(cfg)
    op = cfg.operator
    step = op.pause_s + op.raise_s + op.settle_s + op.hold_s + op.lower_s
    first = tl.between(0.0, 2 * step)
    assert [u.text for u in first] == ["pick"]
    assert abs(first[0].t - (step + op.pause_s + op.raise_s)) < 1e-9
    assert len(tl.between(0.0, 2 * step * 3)) == 3
    assert tl.between(first[0].t, first[0].t + 0.1) == []  # (t0, t1]: once only
    once = SpeechTimeline(
        cfg.model_copy(update={"script": cfg.script.model_copy(update={"loop": False})})
    )
    assert len(once.between(0.0, 100.0)) == 1


def test_detections_tick_at_their_rate_with_every_object() -> None:
    cfg = SimConfig()
    tl = DetectionTimeline(cfg)
    assert tl.ticks_between(0.0, 1.0) == [1, 2, 3, 4, 5]
    dets = tl.detect(3)
    assert {d.id for d in dets} == {o.id for o in cfg.objects}
    assert dets == tl.detect(3)  # deterministic
