"""The fusion criterion: gather the answers arriving within a window after the first one and
decide from them together (see fuse.py); on disagreement say so and ask again."""

from __future__ import annotations

import time

from schemas.action import GoalState, SelectionResult
from services.orchestrator import phrases
from services.orchestrator.context import Selection, SelectionFailed, TaskContext
from services.orchestrator.fusion_rule import AskAgain, Fused, NeedGesture, fuse
from services.orchestrator.race import StrategyGoal, cancel_all, start_all, wait_all, wait_first


def _is_speech(name: str) -> bool:
    return name.startswith("speech")


async def select_fusion(ctx: TaskContext, names: list[str]) -> Selection:
    s = ctx.settings
    for round_no in range(1, s.fusion_rounds + 1):
        goals = await start_all(
            ctx.strategies,
            [(n, ctx.goal(allow_ambiguous=not _is_speech(n))) for n in names],
            ctx.strategy_feedback,
        )
        try:
            live = [g for g in goals if g.status is not GoalState.REJECTED]
            if not live:
                raise SelectionFailed("no strategy server answered", phrases.unavailable())
            first = await wait_first(live, ctx.remaining())
            if first is None:
                raise SelectionFailed(f"timed out: {ctx.missing()}", phrases.not_caught())
            await wait_all(live, min(s.fusion_window_s, ctx.remaining()))
        finally:
            await cancel_all([g for g in goals if not g.done()], s.cancel_wait_s)
        _check_lost(ctx, goals)
        speech = _answer(ctx, goals, speech=True)
        gesture = _answer(ctx, goals, speech=False)
        ctx.feedback(
            "fusion",
            f"round {round_no}: speech {_label(speech)}, gesture {_label(gesture)}",
        )
        decision = fuse(speech, gesture, s.fusion_disagree_m)
        if isinstance(decision, Fused):
            return Selection(decision.result, decision.used)
        if isinstance(decision, NeedGesture):
            return await _gesture_in_group(ctx, decision.group)
        assert isinstance(decision, AskAgain)
        ctx.feedback("ask_again", decision.reason)
        ctx.say(decision.text)
        ctx.since = time.time()  # a new round hears and sees only what comes after the question
        ctx.text = None
    raise SelectionFailed(f"no agreement after {s.fusion_rounds} rounds", phrases.gave_up())


def _check_lost(ctx: TaskContext, goals: list[StrategyGoal]) -> None:
    for g in goals:
        if g.status is GoalState.LOST:
            name = ctx.strategies.name_of(g)
            ctx.feedback("lost", f"{name}: LOST: {g.reason}")
            ctx.say(phrases.lost(name))
            if ctx.settings.on_lost == "abort":
                raise SelectionFailed(f"{name} LOST: {g.reason}", phrases.lost(name))


def _answer(ctx: TaskContext, goals: list[StrategyGoal], *, speech: bool) -> SelectionResult | None:
    for g in goals:
        if _is_speech(ctx.strategies.name_of(g)) != speech:
            continue
        if g.status is GoalState.SUCCEEDED and g.result is not None:
            return g.result
    return None


def _label(r: SelectionResult | None) -> str:
    if r is None:
        return "none"
    return f"{r.kind} {r.target_id}" + (" (ambiguous)" if r.ambiguous else "")


async def _gesture_in_group(ctx: TaskContext, group: SelectionResult) -> Selection:
    s = ctx.settings
    ctx.say(phrases.which(group.target_name))
    g = await ctx.strategies.start(
        s.group_strategy, ctx.goal(group=group.target_id), ctx.strategy_feedback
    )
    try:
        if g.status is GoalState.REJECTED:
            raise SelectionFailed(f"{s.group_strategy} REJECTED: {g.reason}", phrases.unavailable())
        await g.wait(max(ctx.remaining(), 0.0))
    finally:
        await cancel_all([g], s.cancel_wait_s)
    if g.status is GoalState.SUCCEEDED and g.result is not None:
        return Selection(g.result, [group.strategy, s.group_strategy])
    if g.status is GoalState.LOST:
        raise SelectionFailed(
            f"{s.group_strategy} LOST: {g.reason}", phrases.lost(s.group_strategy)
        )
    if not g.done():
        raise SelectionFailed(f"timed out: {ctx.missing()}", phrases.not_caught())
    raise SelectionFailed(f"{s.group_strategy} {g.status.value}: {g.reason}", phrases.not_caught())
