"""`deixis record` then `deixis replay` over loopback Zenoh: same keys, encodings, bytes and
order, on time; a damaged recording stops replay at the bad record with the file and offset."""

from __future__ import annotations

import json
import random
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from schemas.codec import encode
from schemas.interaction import Say, Transcript
from services.recorder.child import READY_TEXT
from tests.helpers.net import Net
from tests.helpers.processes import run_deixis, start_deixis, stop_deixis

pytestmark = pytest.mark.integration

PREFIX = "deixis/demo/rt"
#: The first samples of a fresh link (the large ones most) are slower while its TCP window
#: grows, live and replayed alike: these warm the links up and are left out of the timing
#: figures (not of the equality checks).
WARMUP_SIZES = (100, 200_000, 100, 200_000, 5000, 200_000, 100, 200_000, 5000, 200_000)


def _client(net: Net) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def _wait_ready(proc: subprocess.Popen[str], timeout: float = 20.0) -> list[str]:
    """Read the recorder's stderr until it says it records (then keep draining it)."""
    assert proc.stderr is not None
    seen: list[str] = []
    ready = threading.Event()

    def pump() -> None:
        assert proc.stderr is not None
        try:
            for line in proc.stderr:
                seen.append(line)
                if line.startswith(READY_TEXT):
                    ready.set()
        except ValueError:  # closed by stop_deixis' communicate: the recorder has stopped
            pass
        ready.set()

    threading.Thread(target=pump, daemon=True).start()
    assert ready.wait(timeout) and any(s.startswith(READY_TEXT) for s in seen), seen
    return seen


def _samples() -> list[tuple[str, str, bytes]]:
    """Warm-up puts, then a mix of keys and encodings: deixis messages, a JPEG-like put, a
    plain put, a big blob."""
    rng = random.Random(5)
    out: list[tuple[str, str, bytes]] = [
        (f"{PREFIX}/warmup", "zenoh/bytes", rng.randbytes(size)) for size in WARMUP_SIZES
    ]
    for i in range(120):
        kind = i % 4
        if kind == 0:
            payload, enc = encode(Say(text=f"say {i}", stamp=time.time()))
            out.append((f"{PREFIX}/a/say", enc, payload))
        elif kind == 1:
            payload, enc = encode(Transcript(text=f"word {i}", source="test", stamp=time.time()))
            out.append((f"{PREFIX}/a/transcript", enc, payload))
        elif kind == 2:
            out.append(
                (f"{PREFIX}/b/projection", "image/jpeg", rng.randbytes(rng.randint(1, 5000)))
            )
        else:
            out.append((f"{PREFIX}/b/blob", "zenoh/bytes", rng.randbytes(200_000)))
    return out


def test_record_then_replay_gives_the_same_samples_in_order_on_time(
    net: Net, hub: object, tmp_path: Path
) -> None:
    path = tmp_path / "rt.mcap"
    recorder = start_deixis("record", str(path), f"{PREFIX}/**", "--json", "--quiet", env=net.env)
    _wait_ready(recorder)
    session = _client(net)
    sent = _samples()
    rng = random.Random(7)
    try:
        time.sleep(0.5)
        pubs = {k: session.declare_publisher(k) for k in {s[0] for s in sent}}
        time.sleep(0.3)
        for key, enc, payload in sent:
            pubs[key].put(payload, encoding=zenoh.Encoding(enc))
            time.sleep(rng.uniform(0.002, 0.03))
        time.sleep(0.5)
        code, out, _ = stop_deixis(recorder)
        assert code == 0
        summary = json.loads(out.strip().splitlines()[-1])
        assert summary["messages"] == len(sent) and summary["dropped"] == 0, summary

        got: list[tuple[str, str, bytes, float]] = []

        def on_sample(sample: zenoh.Sample) -> None:
            got.append(
                (
                    str(sample.key_expr),
                    str(sample.encoding),
                    sample.payload.to_bytes(),
                    time.monotonic(),
                )
            )

        sub = session.declare_subscriber(f"{PREFIX}/**", on_sample)
        time.sleep(0.3)
        replay = run_deixis("replay", str(path), "--speed", "1", env=net.env, timeout=60)
        assert replay.returncode == 0, replay.stderr
        time.sleep(0.3)
        assert [(k, e, p) for k, e, p, _ in got] == sent

        from services.mcaplog.reader import read_samples

        recorded = list(read_samples(path))
        assert [(r.key, r.encoding, r.payload) for r in recorded] == sent
        log_s = np.array([r.log_time_ns for r in recorded], dtype=np.int64)
        recorded_offsets = (log_s - log_s[0]) / 1e9
        replayed_offsets = np.array([g[3] for g in got]) - got[0][3]
        # Each sample's timing error against the schedule, up to one constant (the transport's
        # latency, and which of the two clocks' zero the first sample happened to set).
        error = (replayed_offsets - recorded_offsets)[len(WARMUP_SIZES) :]
        delta_ms = np.abs(error - np.median(error)) * 1000.0
        # The schedule is absolute: errors do not add up over the ~2.5 s, and a late sample
        # does not delay the next. Median and p95 are the claim; the max only catches a
        # runaway (one stall of a loaded 2-core box may cost ten ms or more).
        assert np.median(delta_ms) <= 2.0, delta_ms
        assert np.percentile(delta_ms, 95) <= 5.0, delta_ms
        assert delta_ms.max() <= 25.0, delta_ms

        got.clear()
        fast = run_deixis(
            "replay", str(path), "--speed", "max", "--keys", f"{PREFIX}/a/*", env=net.env
        )
        assert fast.returncode == 0, fast.stderr
        time.sleep(0.3)
        assert [(k, e, p) for k, e, p, _ in got] == [s for s in sent if "/a/" in s[0]]
        sub.undeclare()  # type: ignore[no-untyped-call]
    finally:
        session.close()  # type: ignore[no-untyped-call]


@pytest.mark.parametrize("damage", ["truncated", "corrupt"])
def test_a_damaged_recording_replays_up_to_the_bad_record_then_says_where(
    net: Net, hub: object, tmp_path: Path, damage: str
) -> None:
    from services.mcaplog.reader import RecordingError, read_samples
    from services.mcaplog.writer import McapLogWriter

    full = tmp_path / "full.mcap"
    rng = random.Random(3)
    with McapLogWriter(full) as writer:
        for i in range(40):
            writer.write(f"{PREFIX}/big", "zenoh/bytes", rng.randbytes(300_000), 1_000_000 * i)
    data = bytearray(full.read_bytes())
    bad = tmp_path / f"{damage}.mcap"
    if damage == "truncated":
        bad.write_bytes(bytes(data[: len(data) // 2]))
    else:
        data[len(data) // 2] ^= 0xFF
        bad.write_bytes(bytes(data))
    readable = 0
    with pytest.raises(RecordingError) as caught:
        for _ in read_samples(bad):
            readable += 1
    assert 0 < readable < 40

    session = _client(net)
    got: list[bytes] = []
    try:
        sub = session.declare_subscriber(f"{PREFIX}/**", lambda s: got.append(s.payload.to_bytes()))
        time.sleep(0.3)
        replay = run_deixis("replay", str(bad), "--speed", "max", env=net.env)
        time.sleep(0.3)
        sub.undeclare()  # type: ignore[no-untyped-call]
    finally:
        session.close()  # type: ignore[no-untyped-call]
    assert replay.returncode == 1, replay.stderr
    assert "Traceback" not in replay.stderr
    said = replay.stderr.strip().splitlines()[-1]
    assert str(bad) in said and f"at byte {caught.value.offset}" in said, said
    assert f"the {readable} samples before it were replayed" in said, said
    assert len(got) == readable


def test_the_latest_values_are_asked_at_start_and_answered_during_replay(
    net: Net, hub: object, tmp_path: Path
) -> None:
    """A recording started on a running cell asks the workspace owner (a calibrator, the
    camera's table) for it; replay answers a pointer's query for it from the recording."""
    from schemas.examples import example_messages
    from schemas.workspace import Workspace

    table = next(m for m in example_messages() if isinstance(m, Workspace))
    payload, enc = encode(table)
    session = _client(net)
    try:
        owner = session.declare_queryable(
            "deixis/demo/workspace",
            lambda q: q.reply(q.key_expr, payload, encoding=zenoh.Encoding(enc)),
        )
        time.sleep(0.3)
        path = tmp_path / "late.mcap"
        recorder = start_deixis("record", str(path), "--json", "--quiet", env=net.env)
        _wait_ready(recorder)
        pub = session.declare_publisher("deixis/demo/rt/tick")
        for i in range(20):  # 2 s of something else
            pub.put(bytes([i]))
            time.sleep(0.1)
        code, _, _ = stop_deixis(recorder)
        assert code == 0
        owner.undeclare()  # type: ignore[no-untyped-call]
        from services.mcaplog.reader import read_samples

        recorded = [(s.key, s.encoding, s.payload) for s in read_samples(path)]
        assert ("deixis/demo/workspace", enc, payload) in recorded

        replay = start_deixis("replay", str(path), env=net.env)
        try:
            answers: list[bytes] = []
            deadline = time.monotonic() + 10
            while not answers and time.monotonic() < deadline:
                replies = session.get("deixis/demo/workspace", timeout=0.5)
                answers = [r.ok.payload.to_bytes() for r in replies if r.ok is not None]
        finally:
            code, _, err = stop_deixis(replay)
        assert code == 0, err
        assert answers == [payload]
    finally:
        session.close()  # type: ignore[no-untyped-call]
