"""Fuzz every key a running service subscribes to and every query it answers, over real Zenoh.

The demo cell's services run as real processes (online correction on, so the confirmation keys
are subscribed too; the view and the ROS 2 node beside them). The subscriptions come from what
each node declared (its DEBUG log), matched to its manifest for the message type. For each key,
hypothesis draws batches of hostile payloads (`tests/helpers/fuzz.py`); the same codec and size
limit decide here what each service must reject, and by which kind. Pass: every process alive
and publishing its status, every rejection counted by kind (exactly, summed over each service's
keys), every put received, and the pointer's points going on through it all.

`--hypothesis-profile deep` puts 10,000 messages on each key; the default `ci` profile fewer.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import zenoh
from hypothesis import HealthCheck, given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from schemas import keys
from schemas.base import Message
from schemas.codec import DecodeError, decode
from schemas.pointer import PointedPoint
from schemas.status import ServiceStatus
from services.registry import service_manifest
from services.runtime.manifest import Declared, KeyUse
from settings import Settings
from tests.helpers.fuzz import Payload, payloads, verdict
from tests.helpers.net import Net, free_port
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd, wait_until

pytestmark = pytest.mark.integration

CELL = "demo"
DECLARED = "services.runtime.node: declared "
#: Messages per key: batches of BATCH, as many as the hypothesis profile runs examples.
BATCH = 25
EXAMPLES = {"deep": 400}  # 10,000 per key
CI_EXAMPLES = 2  # 50 per key
ONLINE = "pointer.online_correction.enabled=true"
SERVICES: dict[str, list[str]] = {
    "camera": ["run", "camera"],
    "pose": ["run", "pose"],
    "pointer": ["run", "pointer", "--set", ONLINE],
    "snap": ["run", "snap"],
    "orchestrator": ["run", "orchestrator", "--set", ONLINE],
    "ros2": ["run", "ros2"],
    "view": ["run", "view", "--set", "view.port=0"],
}
#: A concrete chunk for each placeholder a subscription leaves as `*`.
CHUNKS = {"cam": "cam0", "hand": "right", "mode": "deixis", "variant": "reference"}


def only(targets: dict[str, Target]) -> dict[str, Target]:
    """The keys `DEIXIS_FUZZ_KEYS` names (comma-separated parts of keys), for a deep run of a few."""
    wanted = [w for w in os.environ.get("DEIXIS_FUZZ_KEYS", "").split(",") if w]
    return {k: t for k, t in targets.items() if not wanted or any(w in k for w in wanted)}


def examples_per_key() -> int:
    return EXAMPLES.get(hsettings.get_current_profile_name(), CI_EXAMPLES)


@dataclass
class Proc:
    name: str
    args: list[str]
    log: Path
    popen: subprocess.Popen[str] | None = None

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def declarations(self) -> list[Declared]:
        return [
            Declared.from_text(line.split(DECLARED, 1)[1])
            for line in self.text().splitlines()
            if DECLARED in line
        ]

    def settings(self, net: Net) -> Settings:
        sets = [self.args[i + 1] for i, a in enumerate(self.args) if a == "--set"]
        return net.settings(*sets)


@dataclass
class Cell:
    net: Net
    procs: dict[str, Proc]
    session: zenoh.Session
    statuses: dict[str, ServiceStatus] = field(default_factory=dict)
    points: list[tuple[float, PointedPoint]] = field(default_factory=list)

    def alive(self) -> list[str]:
        return [n for n, p in self.procs.items() if p.popen is not None and p.popen.poll() is None]


def _start(p: Proc, net: Net) -> None:
    with open(p.log, "w") as out:
        p.popen = subprocess.Popen(
            deixis_cmd(*p.args, "--log-level", "DEBUG"),
            cwd=ROOT,
            env=net.env,
            stdout=out,
            stderr=subprocess.STDOUT,
            text=True,
            stdin=subprocess.DEVNULL,
        )


def _stop(p: Proc) -> int:
    assert p.popen is not None
    if p.popen.poll() is None:
        p.popen.send_signal(signal.SIGINT)
    try:
        return p.popen.wait(timeout=20)
    except subprocess.TimeoutExpired:
        p.popen.kill()
        return p.popen.wait()


def _session(net: Net) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


@pytest.fixture(scope="module")
def cell(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cell]:
    from services.runtime.session import open_hub

    net = Net(free_port())
    logs = tmp_path_factory.mktemp("fuzz")
    hub = open_hub(net.settings().zenoh)
    procs = {n: Proc(n, a, logs / f"{n}.log") for n, a in SERVICES.items()}
    for p in procs.values():
        _start(p, net)
    session = _session(net)
    c = Cell(net, procs, session)

    def on_status(sample: zenoh.Sample) -> None:
        """The services' statuses: the fuzz put on `status/x` is not one."""
        try:
            st = decode(sample.payload.to_bytes(), ServiceStatus, str(sample.encoding))
        except DecodeError:
            return
        c.statuses[st.service] = st

    def on_point(sample: zenoh.Sample) -> None:
        """The pointer's points: the fuzz on this key (bad, or stamped long ago) is not one."""
        try:
            point = decode(sample.payload.to_bytes(), PointedPoint, str(sample.encoding))
        except DecodeError:
            return
        if abs(point.stamp - time.time()) < 5.0:
            c.points.append((time.monotonic(), point))

    subs = [
        session.declare_subscriber(keys.status_all(CELL), on_status),
        session.declare_subscriber(keys.pointer_hand(CELL, "cam0", "right"), on_point),
    ]
    try:
        for p in procs.values():
            assert wait_until(lambda p=p: f"lifecycle: {p.name} ready" in p.text(), 90), (
                p.name + ":\n" + p.text()[-3000:]
            )
        yield c
    finally:
        for s in subs:
            s.undeclare()  # type: ignore[no-untyped-call]
        session.close()  # type: ignore[no-untyped-call]
        codes = {n: _stop(p) for n, p in reversed(procs.items())}
        hub.close()  # type: ignore[no-untyped-call]
    assert all(code == 0 for code in codes.values()), codes


def _concrete(use: KeyUse, declared: str, settings: Settings) -> str:
    """The declared key with each `*` filled from the template's placeholder there."""
    chunks = declared.split("/")
    template = use.template.split("/")
    out = []
    for i, c in enumerate(chunks):
        if c != "*":
            out.append(c)
            continue
        name = template[i].strip("{}") if i < len(template) else ""
        out.append(settings.snap.strategies[0] if name == "strategy" else CHUNKS.get(name, "x"))
    return "/".join(out)


@dataclass
class Target:
    """A concrete key, its message type, and the services that take it (with their limits)."""

    key: str
    message: type[Message]
    takers: dict[str, int] = field(default_factory=dict)  # service -> payload limit
    counted_received: set[str] = field(default_factory=set)  # services with a queue


def _limit(settings: Settings, cls: type[Message]) -> int:
    from schemas.codec import blob_layout

    z = settings.zenoh
    if blob_layout(cls):
        return z.frame_limit(settings.camera.width, settings.camera.height)
    return z.max_payload_bytes


def subscriptions(c: Cell, role: str) -> dict[str, Target]:
    """Every concrete key some service declared in `role`, typed by its manifest."""
    targets: dict[str, Target] = {}
    for name, p in c.procs.items():
        manifest = service_manifest(name)
        s = p.settings(c.net)
        for d in p.declarations():
            if d.role != role:
                continue
            use = manifest.match(d, CELL, s)
            assert use is not None, (name, d)
            cls = use.request if role == "serve" else use.message
            if cls is None:
                continue  # a raw subscription (JPEG) or a queryable that takes no request
            key = _concrete(use, d.key, s)
            t = targets.setdefault(key, Target(key, cls))
            assert t.message is cls, (key, t.message, cls)
            t.takers[name] = _limit(s, cls)
            if d.policy is not None:
                t.counted_received.add(name)
    return targets


def _put_fuzz(c: Cell, t: Target, n_examples: int) -> tuple[int, dict[str, Counter[str]]]:
    """Put n_examples x BATCH payloads on `t.key`; what each taker must count, by kind."""
    expect: dict[str, Counter[str]] = defaultdict(Counter)
    sent = 0
    pub = c.session.declare_publisher(t.key, congestion_control=zenoh.CongestionControl.BLOCK)

    @hsettings(
        max_examples=n_examples,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(st.lists(payloads(t.message), min_size=BATCH, max_size=BATCH))
    def feed(batch: list[Payload]) -> None:
        nonlocal sent
        for p in batch:
            enc = zenoh.Encoding(p.encoding)
            seen = Payload(p.data, str(enc), p.what)  # what the service will see
            pub.put(p.data, encoding=enc)
            sent += 1
            for name, limit in t.takers.items():
                kind = verdict(seen, t.message, limit)
                if kind is not None:
                    expect[name][kind] += 1
        time.sleep(0.005 * BATCH)  # a paced burst, so FIFO queues are not the test

    feed()
    pub.undeclare()  # type: ignore[no-untyped-call]
    return sent, expect


def test_every_subscribed_key_takes_fuzz_without_a_crash(cell: Cell) -> None:
    targets = subscriptions(cell, "subscribe")
    assert len(targets) >= 15, sorted(targets)
    targets = only(targets)
    assert wait_until(lambda: set(SERVICES) <= set(cell.statuses) and len(cell.points) > 30, 60)
    time.sleep(1.5)
    base = {n: cell.statuses[n].model_copy(deep=True) for n in SERVICES}
    started = time.monotonic()
    points_before = [t for t, _ in cell.points if t > started - 5.0]
    n_examples = examples_per_key()
    sent: dict[str, int] = {}
    expect: dict[str, Counter[str]] = defaultdict(Counter)
    per_key_expect: dict[tuple[str, str], int] = {}
    valid: Counter[str] = Counter()  # payloads each service must take, over all its keys
    for key, t in sorted(targets.items()):
        t0 = time.monotonic()
        count, exp = _put_fuzz(cell, t, n_examples)
        print(f"fuzz {key}: {count} messages in {time.monotonic() - t0:.1f} s", flush=True)
        sent[key] = count
        for name, kinds in exp.items():
            expect[name] += kinds
        for name in t.takers:
            per_key_expect[(name, key)] = sum(exp[name].values())
            valid[name] += count - per_key_expect[(name, key)]
    took = time.monotonic() - started

    def counted() -> bool:
        return all(
            cell.statuses[n].rejected_reasons.get(k, 0) - base[n].rejected_reasons.get(k, 0) >= c
            for n, kinds in expect.items()
            for k, c in kinds.items()
        )

    assert wait_until(counted, 30), _report(cell, base, expect, per_key_expect)
    time.sleep(2.5)  # one more status each: nothing counted twice, nothing late
    print(_report(cell, base, expect, per_key_expect))
    assert cell.alive() == list(SERVICES), {n: p.text()[-2000:] for n, p in cell.procs.items()}
    now = time.time()
    for n, status in cell.statuses.items():
        if n in SERVICES:
            assert now - status.stamp < 3.0, f"{n} stopped publishing its status"
    for n, kinds in expect.items():
        now_st, b = cell.statuses[n], base[n]
        extra = 0
        for k in set(now_st.rejected_reasons) | set(kinds):
            got = now_st.rejected_reasons.get(k, 0) - b.rejected_reasons.get(k, 0)
            # Each payload the codec refuses is counted under the kind the codec gives it.
            assert got >= kinds.get(k, 0), (n, k, got, _report(cell, base, expect, per_key_expect))
            extra += got - kinds.get(k, 0)
        # More only from what the codec takes and the service still refuses: its own checks
        # (a goal envelope's inner message, a People2D the size of no frame, a wrong camera).
        assert extra <= valid[n], (n, extra, valid[n], _report(cell, base, expect, per_key_expect))
    for (n, key), c in per_key_expect.items():
        now_st, b = cell.statuses[n], base[n]
        got = now_st.rejected.get(key, 0) - b.rejected.get(key, 0)
        # A payload the codec takes may still be refused by the service (its own checks).
        assert c <= got <= sent[key], (n, key, got, c, sent[key])
        if n in targets[key].counted_received:
            received = now_st.received.get(key, 0) - b.received.get(key, 0)
            assert received >= sent[key], (n, key, received, sent[key])
    during = [t for t, _ in cell.points if started <= t <= started + took]
    rate_before, rate_during = len(points_before) / 5.0, len(during) / took
    assert rate_during >= 0.5 * rate_before, (rate_before, rate_during)
    print(
        f"fuzz: {len(targets)} keys x {n_examples * BATCH} messages in {took:.1f} s; "
        f"points/s {rate_before:.1f} before, {rate_during:.1f} during"
    )


def _report(
    cell: Cell,
    base: dict[str, ServiceStatus],
    expect: dict[str, Counter[str]],
    per_key: dict[tuple[str, str], int] | None = None,
) -> str:
    """Per service the rejections expected and counted by kind; then every (service, key) that
    counted fewer rejections than expected, with how many it received there."""
    lines = []
    for n, kinds in expect.items():
        now_st, b = cell.statuses[n], base[n]
        got = {
            k: now_st.rejected_reasons.get(k, 0) - b.rejected_reasons.get(k, 0)
            for k in set(kinds) | set(now_st.rejected_reasons)
        }
        lines.append(f"{n}: expected {dict(kinds)} got {got}")
    for (n, key), c in sorted((per_key or {}).items()):
        now_st, b = cell.statuses[n], base[n]
        got_key = now_st.rejected.get(key, 0) - b.rejected.get(key, 0)
        if got_key < c:
            received = now_st.received.get(key, 0) - b.received.get(key, 0)
            lines.append(f"  short: {n} on {key}: {got_key} of {c} rejected, {received} received")
    return "\n".join(lines)


def _query_all(c: Cell, key: str, batch: list[Payload], timeout_s: float = 10.0) -> int:
    """Send every query at once; how many were answered (a reply or an error reply)."""
    answered: list[int] = []
    done: list[int] = []

    def on_reply(reply: zenoh.Reply) -> None:
        answered.append(1)

    for p in batch:
        c.session.get(
            key,
            zenoh.handlers.Callback(on_reply, lambda: done.append(1)),
            payload=p.data,
            encoding=zenoh.Encoding(p.encoding),
            timeout=timeout_s,
        )
    wait_until(lambda: len(done) >= len(batch), timeout_s + 2)
    return len(answered)


def _query_fuzz(c: Cell, t: Target, n_examples: int) -> tuple[Counter[str], int]:
    """Query `t.key` with n_examples x BATCH hostile requests: what each server must count
    (payloads it must refuse), and how many queries went unanswered."""
    per: Counter[str] = Counter()
    unanswered = 0

    @hsettings(
        max_examples=n_examples,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(st.lists(payloads(t.message), min_size=BATCH, max_size=BATCH))
    def feed(batch: list[Payload]) -> None:
        nonlocal unanswered
        unanswered += len(batch) - _query_all(c, t.key, batch)
        for p in batch:
            seen = Payload(p.data, str(zenoh.Encoding(p.encoding)), p.what)
            for name, limit in t.takers.items():
                if verdict(seen, t.message, limit) is not None:
                    per[name] += 1

    feed()
    return per, unanswered


def test_every_queryable_answers_fuzz_and_counts_it(cell: Cell) -> None:
    served = subscriptions(cell, "serve")
    assert any(k.endswith("/send_goal") for k in served), sorted(served)
    served = only(served)
    assert wait_until(lambda: set(SERVICES) <= set(cell.statuses), 60)
    time.sleep(1.5)
    base = {n: cell.statuses[n].model_copy(deep=True) for n in SERVICES}
    n_examples = examples_per_key()
    expect: dict[tuple[str, str], int] = {}
    unanswered: dict[str, int] = {}

    for key, t in sorted(served.items()):
        per, unanswered[key] = _query_fuzz(cell, t, n_examples)
        for name in t.takers:
            expect[(name, key)] = per[name]
    assert all(v == 0 for v in unanswered.values()), unanswered

    def counted() -> bool:
        return all(
            cell.statuses[n].rejected.get(k, 0) - base[n].rejected.get(k, 0) >= c
            for (n, k), c in expect.items()
        )

    assert wait_until(counted, 30), {
        (n, k): (cell.statuses[n].rejected.get(k, 0) - base[n].rejected.get(k, 0), c)
        for (n, k), c in expect.items()
    }
    assert cell.alive() == list(SERVICES)
    # Workspace, camera info and robot frame take no request: any payload gets the same answer.
    for key in (keys.workspace(CELL), keys.camera_info(CELL, "cam0")):
        assert _query_all(cell, key, [Payload(b"\xc1garbage", "", "bytes")] * 20) >= 20, key


def _err_text(reply: zenoh.Reply) -> str:
    return reply.err.payload.to_bytes().decode() if reply.err else ""


def test_the_action_protocol_under_odd_requests(cell: Cell) -> None:
    """A result or a cancel for a goal nobody sent, a cancel of a finished goal, a flood of
    result queries: each answered by the protocol's rules, and the server goes on."""
    from schemas.action import (
        CancelRequest,
        CancelResponse,
        GoalRequest,
        GoalResponse,
        GoalState,
        ResultRequest,
        ResultResponse,
    )
    from schemas.codec import encode

    prefix = keys.orchestrator_action(CELL)

    def ask(part: str, msg: Message, cls: type[Message]) -> list[Message]:
        payload, enc = encode(msg)
        out: list[Message] = []
        for r in cell.session.get(
            f"{prefix}/_action/{part}", payload=payload, encoding=zenoh.Encoding(enc), timeout=5
        ):
            if r.ok is not None:
                out.append(decode(r.ok.payload.to_bytes(), cls, str(r.ok.encoding)))
        return out

    unknown = "00000000-0000-4000-8000-00000000dead"
    [res] = ask("get_result", ResultRequest(goal_id=unknown), ResultResponse)
    assert isinstance(res, ResultResponse) and res.status is GoalState.UNKNOWN
    [can] = ask("cancel_goal", CancelRequest(goal_id=unknown), CancelResponse)
    assert isinstance(can, CancelResponse) and can.return_code == "UNKNOWN_GOAL_ID"
    # A goal that cannot be a task is refused; then one that ends, cancelled, and cancelled again.
    [bad] = ask("send_goal", GoalRequest(goal_id=unknown, goal={"nope": 1}), GoalResponse)
    assert isinstance(bad, GoalResponse) and not bad.accepted
    gid = "00000000-0000-4000-8000-00000000beef"
    [ok] = ask("send_goal", GoalRequest(goal_id=gid, goal={"task": "pick"}), GoalResponse)
    assert isinstance(ok, GoalResponse) and ok.accepted, ok
    [first] = ask("cancel_goal", CancelRequest(goal_id=gid), CancelResponse)
    assert isinstance(first, CancelResponse) and first.return_code == "NONE"
    assert wait_until(
        lambda: (
            ask("get_result", ResultRequest(goal_id=gid), ResultResponse)[0].status  # type: ignore[attr-defined]
            is GoalState.CANCELED
        ),
        10,
    )
    [again] = ask("cancel_goal", CancelRequest(goal_id=gid), CancelResponse)
    assert isinstance(again, CancelResponse) and again.return_code == "GOAL_TERMINATED"
    # A flood of result queries, long-polls among them: every one answered, the server alive.
    flood = [
        Payload(*encode(ResultRequest(goal_id=g, wait_s=0.5)), "flood")
        for g in [gid, unknown] * 250
    ]
    t0 = time.monotonic()
    assert _query_all(cell, f"{prefix}/_action/get_result", flood, 15) == len(flood)
    print(f"result flood: {len(flood)} queries answered in {time.monotonic() - t0:.2f} s")
    assert cell.alive() == list(SERVICES)
