"""What grows with uptime is bounded (counter keys, log slots, action-goal history), the soak's
arithmetic (slopes, a growing queue), and the outage meter behind `zenoh_outages`."""

from __future__ import annotations

import asyncio
import logging
import os

import pytest

from lab.bench.growth import Sample, judge, queue_grows, slope_per_hour
from lab.bench.rss import memory_parts
from schemas.action import SelectionFeedback, SelectionGoal, SelectionResult
from services.runtime.actions.client import KEEP_FINISHED_S, ActionClient
from services.runtime.actions.server import ActionServer, GoalAborted, ServerGoal
from services.runtime.counters import OTHER_KEY, Counters
from services.runtime.lifecycle import OutageMeter
from services.runtime.logs import MAX_SLOTS, RateLimitedLog
from services.runtime.node import Node
from settings import load_settings


def test_a_counter_table_holds_at_most_its_limit_of_keys() -> None:
    c = Counters(limit=3)
    for i in range(10):
        c.received[f"k{i}"] += 1
    c.received["k0"] += 5
    assert dict(c.received) == {"k0": 6, "k1": 1, "k2": 1, OTHER_KEY: 7}
    assert c.total("received") == 15
    assert c.dropped["never"] == 0 and "never" not in c.dropped


def test_the_bad_input_log_forgets_slots_beyond_its_limit() -> None:
    log = RateLimitedLog(logging.getLogger("test"), interval_s=3600.0)
    for i in range(MAX_SLOTS + 10):
        log.warn("invalid", f"key/{i}", "bad")
    assert len(log._last) <= MAX_SLOTS


def _samples(rss_mb: list[float], queue: list[int] | None = None) -> list[Sample]:
    q = queue or [0] * len(rss_mb)
    return [
        Sample(t_s=10.0 * i, rss=int(r * 1e6), fds=40, queue_max=d, queue_total=d, dropped=i,
               goals_open=0, goals_kept=0)
        for i, (r, d) in enumerate(zip(rss_mb, q, strict=True))
    ]  # fmt: skip


def test_slope_per_hour() -> None:
    assert slope_per_hour([0, 1800, 3600], [100, 101, 102]) == pytest.approx(2.0)
    assert slope_per_hour([0, 1], [1, 2]) is None  # too few samples


def test_a_queue_that_climbs_grows_and_a_full_one_does_not() -> None:
    assert queue_grows([0, 1, 5, 10, 20, 40, 60, 80])
    assert not queue_grows([64] * 8)  # full all along: overload, counted as drops
    assert not queue_grows([0, 1, 0, 2, 1, 3, 2, 4])  # under the floor


def test_judge_fails_a_leak_after_the_warmup_only() -> None:
    warm_then_flat = [100.0, 150.0, 200.0] + [200.0] * 20
    assert judge(_samples(warm_then_flat), warmup_s=25.0, max_slope_mb_per_h=5.0).failures == ()
    leak = [100.0 + 0.01 * i for i in range(40)]  # 10 kB per 10 s = 3.6 MB/h
    assert judge(_samples(leak), 0.0, 5.0).failures == ()
    leak = [100.0 + 0.1 * i for i in range(40)]  # 36 MB/h
    v = judge(_samples(leak), 0.0, 5.0)
    assert v.rss_slope_mb_per_h == pytest.approx(36.0)
    assert v.failures and "RSS slope" in v.failures[0]
    v = judge(_samples([100.0] * 12, [0, 0, 0, 9, 20, 30, 40, 50, 60, 70, 80, 90]), 0.0, 5.0)
    assert any("queue" in f for f in v.failures)
    assert v.max_queue == 90 and v.dropped == 11


def _shm_samples(
    private_mb: list[float], shm_mb: list[float], mapped_mb: list[float]
) -> list[Sample]:
    return [
        Sample(t_s=60.0 * i, rss=int((p + s) * 1e6), fds=40, queue_max=0, queue_total=0,
               dropped=0, goals_open=0, goals_kept=0, rss_shmem=int(s * 1e6),
               shm_mapped=int(m * 1e6))
        for i, (p, s, m) in enumerate(zip(private_mb, shm_mb, mapped_mb, strict=True))
    ]  # fmt: skip


def test_a_shared_memory_pool_first_used_late_is_not_a_leak_but_segments_mapped_again_are() -> None:
    flat = [200.0] * 60
    # One 16 MB pool mapped and filled at minute 25, flat after: the whole RSS reads ~25 MB/h.
    shm = [18.0] * 25 + [34.8] * 35
    v = judge(_shm_samples(flat, shm, shm), warmup_s=0.0, max_slope_mb_per_h=5.0)
    assert v.failures == ()
    assert v.rss_slope_mb_per_h == pytest.approx(0.0, abs=1e-9)
    assert v.rss_total_slope_mb_per_h is not None and v.rss_total_slope_mb_per_h > 5.0
    assert v.shm_steps == 1 and v.peak_shmem_mb == pytest.approx(34.8)
    # A segment mapped every ten minutes: a leak of segments, whatever the private RSS does.
    leak = [18.0 + 16.0 * (i // 10) for i in range(60)]
    v = judge(_shm_samples(flat, leak, leak), warmup_s=0.0, max_slope_mb_per_h=5.0)
    assert v.failures and "shared memory mapped grew 5 times" in v.failures[0]
    # A private leak is judged as before, shared memory flat.
    v = judge(_shm_samples([200.0 + 0.1 * i for i in range(60)], [18.0] * 60, [18.0] * 60),
              warmup_s=0.0, max_slope_mb_per_h=5.0)  # fmt: skip
    assert v.failures and "RSS slope 6.0 MB/h" in v.failures[0]


def test_memory_parts_split_this_process_as_the_kernel_counts_it() -> None:
    parts = memory_parts(os.getpid(), descendants=False)
    assert parts is not None
    assert parts.anon > 0 and parts.file > 0
    assert parts.private + parts.shmem == pytest.approx(parts.rss, rel=0.05)
    assert parts.shmem <= parts.shm_mapped or parts.shm_segments == 0


def test_the_outage_meter_counts_a_loss_and_a_new_router() -> None:
    metrics: dict[str, float] = {}
    m = OutageMeter(metrics)
    m.poll(frozenset(), False, 0.0)  # a peer session not linked yet: not an outage
    m.poll(frozenset({"a"}), True, 1.0)
    assert metrics["zenoh_outages"] == 0
    m.poll(frozenset(), False, 2.0)
    m.poll(frozenset(), False, 3.0)
    m.poll(frozenset({"a"}), True, 7.5)
    assert metrics["zenoh_outages"] == 1 and metrics["zenoh_last_outage_s"] == 5.5
    m.poll(frozenset({"b"}), True, 8.0)  # restarted between two polls: a new router id
    assert metrics["zenoh_outages"] == 2 and metrics["zenoh_last_outage_s"] == 0.0
    m.poll(frozenset({"b"}), True, 9.0)
    assert metrics["zenoh_outages"] == 2


def test_an_action_server_keeps_at_most_its_count_of_finished_goals() -> None:
    async def run() -> tuple[int, dict[str, float]]:
        settings = load_settings(None, ["zenoh.connect=[]", "zenoh.listen=[]"], environ={})
        node = Node("bounds", settings, announce=False)  # a real session, linked to nobody

        async def handler(goal: ServerGoal[SelectionGoal, SelectionFeedback]) -> SelectionResult:
            await asyncio.sleep(0.001)
            raise GoalAborted("done")  # any terminal state would do

        server: ActionServer[SelectionGoal, SelectionResult, SelectionFeedback] = ActionServer(
            node, "deixis/t/snap/gp", SelectionGoal, SelectionFeedback, handler,
            keep_results_s=3600.0, max_kept_results=5,
        )  # fmt: skip
        server.start()
        try:
            for i in range(20):
                server.submit(SelectionGoal(), f"goal-{i}")
            await asyncio.sleep(0.2)
            kept = len(server._goals)
            assert server.status_of("goal-19") is not None  # the newest are the ones kept
            assert server.status_of("goal-0") is None
            return kept, dict(node.metrics)
        finally:
            await server.close()
            await node.close()

    kept, metrics = asyncio.run(run())
    assert kept == 5
    assert metrics["goals_kept.gp"] == 5 and metrics["goals_open.gp"] == 0


def test_an_action_client_forgets_finished_goals_after_a_minute() -> None:
    async def run() -> tuple[int, int]:
        settings = load_settings(None, ["zenoh.connect=[]", "zenoh.listen=[]"], environ={})
        node = Node("bounds", settings, announce=False)
        client: ActionClient[SelectionResult, SelectionFeedback] = ActionClient(
            node, "deixis/t/snap/gp", SelectionResult, SelectionFeedback, query_timeout_s=0.05
        )
        try:
            old = [await client.send_goal(SelectionGoal()) for _ in range(3)]
            assert all(g.done() for g in old)  # no server: rejected after the query timeout
            before = len(client._goals)
            for g in old:
                assert g.finished_at is not None
                g.finished_at -= KEEP_FINISHED_S + 1.0
            await client.send_goal(SelectionGoal())
            return before, len(client._goals)
        finally:
            await node.close()

    before, after = asyncio.run(run())
    assert (before, after) == (3, 1)
