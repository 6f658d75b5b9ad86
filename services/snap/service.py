"""The snap service: the configured strategies, each an action server under snap/{strategy}.

It keeps the evidence every strategy may need (pointed points of both hands, detections,
transcripts that count) and re-asks a goal's strategy whenever new evidence arrives.
"""

from __future__ import annotations

import asyncio
import logging
import time

from schemas import keys
from schemas.action import SelectionFeedback, SelectionGoal, SelectionResult
from schemas.base import Hand
from schemas.interaction import Detections, Transcript
from schemas.pointer import PointedPoint
from schemas.status import ServiceStatus
from services.runtime.actions import ActionServer, GoalAborted, ServerGoal
from services.runtime.actions.server import Handler
from services.runtime.bridge import Policy
from services.runtime.clock import PeerClocks
from services.runtime.node import Node
from services.snap.base import Evidence, Failed, Selected, Strategy, TargetObject, Waiting
from services.snap.detections import DetectionStore
from services.snap.evidence import PointHistory, TranscriptHistory
from services.snap.registry import STRATEGIES, check_snap_settings
from services.speech.gate import TranscriptGate
from settings import Settings

log = logging.getLogger(__name__)

#: Longest a waiting goal sleeps without new evidence (so timeouts and staleness are noticed).
IDLE_S = 0.25


class Changes:
    """Wakes every waiting goal when evidence arrives."""

    def __init__(self) -> None:
        self._waiters: set[asyncio.Future[None]] = set()

    def notify(self) -> None:
        for fut in self._waiters:
            if not fut.done():
                fut.set_result(None)
        self._waiters.clear()

    async def wait(self, timeout_s: float) -> None:
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self._waiters.add(fut)
        try:
            await asyncio.wait_for(fut, timeout_s)
        except TimeoutError:
            pass
        finally:
            self._waiters.discard(fut)


class World:
    """The evidence store of one snap service instance."""

    def __init__(self, settings: Settings) -> None:
        snap = settings.snap
        self.snap = snap
        self.points = PointHistory(snap.point_history_s)
        self.detections = DetectionStore(snap.stale_s, snap.merge_m)
        self.transcripts = TranscriptHistory(snap.transcript_history_s)
        self.gate = TranscriptGate(snap.languages, snap.min_confidence)
        self.static = [
            TargetObject(o.id, o.class_name, o.group, o.position[0], o.position[1])
            for o in snap.static_objects
        ]
        self.changes = Changes()
        self.clocks = PeerClocks(window_s=snap.clock_window_s, warn_s=snap.clock_skew_warn_s)
        self.future_keys: set[str] = set()  # keys whose future stamps were warned about

    def objects(self, now: float) -> tuple[list[TargetObject], str]:
        if self.snap.objects == "static":
            return list(self.static), "no static_objects in the cell file"
        return self.detections.objects(now), self.detections.note(now)

    def evidence(self, since: float, needs: frozenset[str]) -> Evidence:
        now = time.time()
        objects, note = self.objects(now) if "objects" in needs else ([], "")
        return Evidence(
            now=now,
            since=since,
            points=self.points.since(since) if "points" in needs else {},
            objects=objects,
            objects_note=note,
            transcripts=self.transcripts.since(since) if "transcripts" in needs else [],
        )


def make_handler(
    name: str, cls: type[Strategy], world: World
) -> Handler[SelectionGoal, SelectionFeedback, SelectionResult]:
    """The goal loop of one hosted strategy: decide, tell what is missing, wait for evidence."""
    snap = world.snap

    async def handle(goal: ServerGoal[SelectionGoal, SelectionFeedback]) -> SelectionResult:
        g = goal.goal
        strategy = cls(g, snap)
        since = g.since if g.since is not None else goal.accepted_at - snap.lookback_s
        deadline = time.monotonic() + g.timeout_s
        last_text: str | None = None
        last_sent = 0.0
        while True:
            decision = strategy.decide(world.evidence(since, cls.needs))
            if isinstance(decision, Selected):
                return decision.result.model_copy(update={"strategy": name})
            if isinstance(decision, Failed):
                raise GoalAborted(decision.reason)
            assert isinstance(decision, Waiting)
            now = time.monotonic()
            if decision.text != last_text or now - last_sent >= snap.feedback_interval_s:
                goal.publish_feedback(
                    SelectionFeedback(
                        text=decision.text, samples=decision.samples, spread_m=decision.spread_m
                    )
                )
                last_text, last_sent = decision.text, now
            remaining = deadline - now
            if remaining <= 0:
                raise GoalAborted(f"timed out after {g.timeout_s:g} s: {decision.text}")
            await world.changes.wait(min(remaining, IDLE_S))

    return handle


def _local_stamp(node: Node, world: World, key: str, stamp: float, received: float) -> float | None:
    """A stamp from another PC on this host's clock; None (dropped, counted, logged) when it is
    still in the future: a PC whose clock runs ahead must not make old evidence look fresh."""
    local = world.clocks.local_stamp(key, stamp, received)
    if local is None:
        node.counters.dropped["future_stamp"] += 1
        say = log.debug if key in world.future_keys else log.warning  # once per key, not 30/s
        world.future_keys.add(key)
        say(
            "%s: stamp %.3f s in the future of its arrival, dropped (its PC's clock is ahead and "
            "not measured yet, or jumped ahead)",
            key,
            stamp - received,
        )
    return local


async def _points(node: Node, world: World, key: str) -> None:
    async for item in node.subscribe(key, PointedPoint, Policy.FIFO, maxsize=512):
        stamp = _local_stamp(node, world, item.key, item.msg.frame_stamp, item.received)
        if stamp is not None and world.points.add(item.msg, stamp):
            world.changes.notify()


async def _detections(node: Node, world: World) -> None:
    key = keys.detections(node.cell)
    async for item in node.subscribe(key, Detections, Policy.FIFO, maxsize=64):
        stamp = _local_stamp(node, world, item.key, item.msg.stamp, item.received)
        if stamp is None:
            continue
        for problem in world.detections.add(item.msg.model_copy(update={"stamp": stamp})):
            node.reject_kind(item.key, "wrong_frame", problem)
        world.changes.notify()


async def _transcripts(node: Node, world: World) -> None:
    key = keys.transcript(node.cell)
    async for item in node.subscribe(key, Transcript, Policy.FIFO, maxsize=64):
        reason = world.gate.reason_to_ignore(item.msg)
        if reason is not None:
            node.counters.dropped[f"transcript_{reason}"] += 1
            continue
        stamp = _local_stamp(node, world, item.key, item.msg.stamp, item.received)
        if stamp is None:
            continue
        world.transcripts.add(item.msg.model_copy(update={"stamp": stamp}))
        world.changes.notify()


async def _clocks(node: Node, world: World) -> None:
    """Every service's status: its PC's clock offset, and which keys it publishes."""
    async for item in node.subscribe(keys.status_all(node.cell), ServiceStatus, Policy.FIFO, 64):
        st = item.msg
        notice = world.clocks.observe(st.instance, st.stamp, item.received, list(st.published))
        if notice is not None:
            say = log.warning if notice.skewed else log.info
            say("%s", notice.text(world.clocks.warn_s))
        node.metrics["peer_clock_offset_ms"] = world.clocks.largest_offset() * 1000.0


def _point_key(s: Settings, hand: Hand) -> str:
    if s.snap.pointer_mode is None:
        return keys.pointer_hand(s.cell, s.camera.id, hand)
    return keys.pointer_hand_mode(s.cell, s.camera.id, hand, s.snap.pointer_mode)


async def main(node: Node) -> None:
    s = node.settings
    check_snap_settings(s)
    world = World(s)
    servers: list[ActionServer[SelectionGoal, SelectionResult, SelectionFeedback]] = []
    for name in s.snap.strategies:
        server: ActionServer[SelectionGoal, SelectionResult, SelectionFeedback] = ActionServer(
            node,
            keys.snap_action(s.cell, name, s.snap.variant),
            SelectionGoal,
            SelectionFeedback,
            make_handler(name, STRATEGIES[name], world),
            keep_results_s=s.snap.keep_results_s,
            status_interval_s=s.status_interval_s,
        )
        server.start()
        servers.append(server)
    tasks = [
        asyncio.create_task(_points(node, world, key))
        for key in (_point_key(s, h) for h in s.snap.hands)
    ]
    tasks += [asyncio.create_task(_detections(node, world))]
    tasks += [asyncio.create_task(_transcripts(node, world))]
    tasks += [asyncio.create_task(_clocks(node, world))]
    where = f" as variant {s.snap.variant!r}" if s.snap.variant else ""
    log.info("snap: serving %s%s", ", ".join(s.snap.strategies), where)
    try:
        while True:
            node.metrics.update(
                goals_active=float(sum(len(srv.active()) for srv in servers)),
                objects=float(len(world.objects(time.time())[0])),
            )
            await asyncio.sleep(1.0)
    finally:
        await asyncio.gather(*(srv.close() for srv in servers), return_exceptions=True)
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
