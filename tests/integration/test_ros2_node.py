"""`deixis run ros2` in a demo cell, seen by a plain Zenoh session that plays the ROS 2 graph as
rmw_zenoh would: its tokens, its data keys, CDR payloads and attachments, a transient-local
/tf_static for a late joiner, and ROS messages sent the other way (transcript, task goal)."""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable
from typing import Any

import pytest
import zenoh
import zenoh.ext

from schemas import keys
from schemas.codec import decode
from schemas.interaction import Transcript
from schemas.pointer import PointedPoint
from schemas.status import ServiceStatus
from services.rmw.attachment import SIZE, Attachment
from services.rmw.names import DEFAULT_QOS, TF_STATIC_QOS, topic_key
from services.ros2 import types as t
from services.ros2.convert import seconds
from tests.helpers.net import Net
from tests.helpers.processes import start_deixis, stop_deixis, wait_until

pytestmark = pytest.mark.integration

DOMAIN = 7
SERVICES = '["camera","pose","pointer","snap","orchestrator","ros2"]'


def _client(net: Net) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def _key(topic: str, type_name: str) -> str:
    return topic_key(DOMAIN, topic, t.ros_type(type_name))


def _ros_put(session: zenoh.Session, key: str, payload: bytes, seq: int) -> None:
    """A put as an rmw_zenoh publisher makes it: CDR and the 33-byte attachment."""
    att = Attachment(seq, time.time_ns(), bytes(range(16))).encode()
    session.put(key, payload, attachment=att)


@pytest.mark.parametrize("points_from", ["pointer", "node"])
def test_a_ros2_graph_sees_the_node_and_drives_deixis(net: Net, points_from: str) -> None:
    """`points_from`: the pointer puts the pointed points as its own ROS 2 node (the default), or
    the ros2 node relays them; either way a ROS graph sees the same topics and values."""
    pointed_node = "deixis_pointer" if points_from == "pointer" else "deixis"
    proc = start_deixis(
        "up",
        "--seconds",
        "45",
        "--json",
        "--quiet",
        "--set",
        f"services={SERVICES}",
        "--set",
        f"ros2.domain_id={DOMAIN}",
        "--set",
        f"ros2.points_from={points_from}",
        env=net.env,
    )
    closers: list[Callable[[], None]] = []
    tokens: set[str] = set()
    samples: list[tuple[str, bytes, bytes | None]] = []
    points: list[PointedPoint] = []
    transcripts: list[Transcript] = []
    statuses: dict[str, ServiceStatus] = {}
    try:
        session = _client(net)
        closers.append(session.close)

        def on_token(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.PUT:
                tokens.add(str(sample.key_expr))

        def on_ros(sample: zenoh.Sample) -> None:
            att = sample.attachment
            samples.append(
                (
                    str(sample.key_expr),
                    sample.payload.to_bytes(),
                    None if att is None else att.to_bytes(),
                )
            )

        def on_status(sample: zenoh.Sample) -> None:
            st = decode(sample.payload.to_bytes(), ServiceStatus)
            statuses[st.service] = st

        subs: list[Any] = [
            session.liveliness().declare_subscriber(
                f"@ros2_lv/{DOMAIN}/**", on_token, history=True
            ),
            session.declare_subscriber(f"{DOMAIN}/**", on_ros),
            session.declare_subscriber(
                keys.pointer_hand("demo", "cam0", "right"),
                lambda s: points.append(decode(s.payload.to_bytes(), PointedPoint)),
            ),
            session.declare_subscriber(
                keys.transcript("demo"),
                lambda s: transcripts.append(decode(s.payload.to_bytes(), Transcript)),
            ),
            session.declare_subscriber(keys.status_all("demo"), on_status),
        ]
        closers[:0] = [sub.undeclare for sub in subs]

        # The graph: a node token and an MP / MS token per topic, as rmw_zenoh spells them.
        # The node: 1 node, 5 publishers (markers, tf, command, selection, task status), 2 subs;
        # and 4 pointed publishers (2 hands, 2 frames) in `pointed_node`: a node of its own
        # (1 token more) when the pointer puts them.
        count = 12 if points_from == "node" else 13
        assert wait_until(lambda: len(tokens) >= count, timeout=40), "\n".join(sorted(tokens))
        assert len(tokens) == count, "\n".join(sorted(tokens))
        names = {k.rsplit("/", 1)[-1]: k.split("/") for k in tokens if "/NN/" in k}
        assert set(names) == {"deixis", pointed_node}, sorted(tokens)
        zids = {}
        for name, parts in names.items():
            assert parts[:2] == ["@ros2_lv", str(DOMAIN)]
            assert re.fullmatch(r"[0-9a-f]{1,32}", parts[2]), "the session id as Zenoh prints it"
            assert parts[3:] == ["0", "0", "NN", "%", "%deixis", name], parts
            zids[name] = parts[2]
        assert len(set(zids.values())) == len(zids), "one node per process, each its session"
        ps = t.ros_type(t.POINT_STAMPED)
        mp = re.compile(
            re.escape(f"@ros2_lv/{DOMAIN}/{zids[pointed_node]}/0/")
            + r"\d+"
            + re.escape(
                f"/MP/%/%deixis/{pointed_node}/%deixis%pointed%right%camera/"
                f"{ps.dds_name}/{ps.hash}/{DEFAULT_QOS.to_keyexpr()}"
            )
        )
        assert any(mp.fullmatch(k) for k in tokens), sorted(tokens)
        for node_zid in zids.values():
            ids = [int(k.split("/")[4]) for k in tokens if k.split("/")[2] == node_zid]
            assert sorted(ids) == list(range(len(ids))), "entity ids unique, from the node's 0"
        tf = t.ros_type(t.TF_MESSAGE)
        assert any(
            k.endswith(f"/MP/%/%deixis/deixis/%tf_static/{tf.dds_name}/{tf.hash}/:1:,1:,:,:,,")
            for k in tokens
        ), sorted(tokens)
        string = t.ros_type(t.STRING)
        for topic in ("transcript", "task"):
            assert any(
                f"/MS/%/%deixis/deixis/%deixis%{topic}/{string.dds_name}/{string.hash}/::,10:,:,:,,"
                in k
                for k in tokens
            ), sorted(tokens)

        # Pointed points: the same values as on the deixis key, with rmw_zenoh's attachment.
        camera_key = _key("/deixis/pointed/right/camera", t.POINT_STAMPED)
        workplane_key = _key("/deixis/pointed/right/workplane", t.POINT_STAMPED)
        assert wait_until(
            lambda: sum(1 for s in samples if s[0] == camera_key) >= 30, timeout=40
        ), {s[0] for s in samples}
        by_stamp = {p.frame_stamp: p for p in list(points) if p.valid}
        matched = 0
        sequences = []
        gids = set()
        for key, payload, att in list(samples):
            if key not in (camera_key, workplane_key):
                continue
            msg = t.deserialize(payload, t.POINT_STAMPED)
            assert att is not None and len(att) == SIZE
            a = Attachment.decode(att)
            pp = by_stamp.get(seconds(msg.header.stamp))
            if pp is None:
                continue
            ref = pp.point if key == camera_key else pp.point_workplane
            assert ref is not None
            assert (msg.point.x, msg.point.y, msg.point.z) == pytest.approx(
                ref.as_tuple(), abs=1e-12
            )
            want = "deixis_camera" if key == camera_key else "deixis_workplane"
            assert msg.header.frame_id == want
            assert abs(a.timestamp_ns - pp.frame_stamp * 1e9) < 1e3
            if key == camera_key:
                sequences.append(a.sequence)
                gids.add(a.gid)
            matched += 1
        assert matched >= 20, matched
        assert sequences == sorted(sequences) and len(set(sequences)) == len(sequences)
        assert len(gids) == 1 and len(next(iter(gids))) == 16

        # Markers for RViz: the table and at least one hand's ray and point.
        markers_key = _key("/deixis/markers", t.MARKER_ARRAY)
        assert wait_until(lambda: any(s[0] == markers_key for s in samples), timeout=10)
        arrays = [t.deserialize(s[1], t.MARKER_ARRAY) for s in list(samples) if s[0] == markers_key]
        namespaces = {m.ns for a in arrays for m in a.markers}
        assert {"table", "ray", "point"} <= namespaces, namespaces

        # /tf_static is transient local: a late joiner still gets the tree, from the cache.
        tf_key = _key("/tf_static", t.TF_MESSAGE)
        late: list[bytes] = []
        late_sub = zenoh.ext.declare_advanced_subscriber(
            session,
            tf_key,
            lambda s: late.append(s.payload.to_bytes()),
            history=zenoh.ext.HistoryConfig(
                detect_late_publishers=True, max_samples=TF_STATIC_QOS.depth
            ),
        )
        closers.insert(0, late_sub.undeclare)
        assert wait_until(lambda: bool(late), timeout=10)
        tree = t.deserialize(late[0], t.TF_MESSAGE)
        assert [(x.header.frame_id, x.child_frame_id) for x in tree.transforms] == [
            ("deixis_workplane", "deixis_camera")
        ]

        # ROS -> deixis: a String transcript becomes a Transcript.
        transcript_key = _key("/deixis/transcript", t.STRING)
        text = "hello from ros two"
        payload = t.serialize(t.new(t.STRING, data=text), t.STRING)
        _ros_put(session, transcript_key, payload, 1)
        assert wait_until(lambda: any(x.text == text for x in transcripts), timeout=10)
        heard = next(x for x in transcripts if x.text == text)
        assert heard.source == "ros2" and heard.is_final

        # A task goal from ROS starts a task; its status comes back on task_status.
        task_key = _key("/deixis/task", t.STRING)
        status_key = _key("/deixis/task_status", t.TASK_STATUS)
        _ros_put(
            session, task_key, t.serialize(t.new(t.STRING, data="pick the big bolt"), t.STRING), 1
        )

        def task_states() -> list[str]:
            return [
                t.deserialize(s[1], t.TASK_STATUS).status
                for s in list(samples)
                if s[0] == status_key
            ]

        assert wait_until(lambda: len(task_states()) >= 2, timeout=20), task_states()
        first = t.deserialize(next(s[1] for s in samples if s[0] == status_key), t.TASK_STATUS)
        assert first.status == "ACCEPTED" and first.task == "pick"
        assert first.text == "pick the big bolt"
        assert task_states()[1] in ("SUCCEEDED", "ABORTED", "CANCELED"), task_states()

        # Bad input: malformed CDR is counted and dropped; a wrong type hash is refused.
        _ros_put(session, transcript_key, b"\x00\x01\x00\x00\xff\xff\xff\x7f", 2)
        wrong = transcript_key.rsplit("/", 1)[0] + "/RIHS01_" + "0" * 64
        _ros_put(session, wrong, payload, 3)

        def reasons() -> dict[str, int]:
            st = statuses.get("ros2")
            return dict(st.rejected_reasons) if st else {}

        assert wait_until(
            lambda: reasons().get("cdr", 0) >= 1 and reasons().get("type_hash", 0) >= 1,
            timeout=10,
        ), reasons()
        assert statuses["ros2"].state == "running"
        assert sum(1 for x in transcripts if x.text == text) == 1
    finally:
        for close in closers:
            close()
        code, _out, err = stop_deixis(proc, timeout=40)
    assert code == 0, err[-3000:]
    assert f"expected {string.hash}" in err, err[-3000:]
    assert "RIHS01_" + "0" * 64 in err
