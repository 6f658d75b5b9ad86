"""The node's presence in a ROS 2 graph on rmw_zenoh: its liveliness tokens, its publishers and
its subscriptions, declared on the service's Zenoh session as rmw_zenoh declares them.

Publishers are Zenoh advanced publishers; a TRANSIENT_LOCAL one keeps a cache of `depth` samples,
is detectable by liveliness and sends sporadic heartbeats (500 ms) when RELIABLE, which is how
rmw_zenoh serves late joiners (`rmw_publisher_data.cpp`). Every put carries the rmw attachment.
A subscription listens on every type hash of its topic, so a publisher with another definition of
the type is seen and refused, by name, instead of silently not matching.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import zenoh
import zenoh.ext

from services.ros2.attachment import Attachment, AttachmentError, gid_of
from services.ros2.names import NodeName, Qos, Reliability, topic_key, topic_key_any_hash
from services.ros2.types import CdrError, RosType, deserialize, ros_type, serialize
from services.runtime.bridge import call_soon

#: rmw_zenoh's SAMPLE_MISS_DETECTION_HEARTBEAT_PERIOD for RELIABLE + TRANSIENT_LOCAL publishers.
HEARTBEAT_S = 0.5


class _Undeclarable(Protocol):
    def undeclare(self) -> None: ...


@dataclass(frozen=True)
class Received:
    """One valid message a subscription took: the key it came on and its attachment (None when
    the publisher sent none, as plain Zenoh tools do)."""

    key: str
    message: Any
    attachment: Attachment | None


#: (key, kind, detail): a sample refused, for the node's counters and rate-limited log.
Refuse = Callable[[str, str, str], None]
Take = Callable[[Received], None]


class RosPublisher:
    """Serialises to CDR and puts with rmw_zenoh's attachment; counts what it published."""

    def __init__(
        self, zpub: zenoh.ext.AdvancedPublisher, key: str, rtype: RosType, token: str
    ) -> None:
        self._zpub = zpub
        self.key = key
        self.type = rtype
        self.token = token
        self.gid = gid_of(token)
        self.sequence = 0
        self.published = 0
        self._lock = threading.Lock()  # the pointed points publish from Zenoh's threads

    def publish(self, message: Any, stamp_ns: int | None = None) -> None:
        self.publish_raw(serialize(message, self.type.name), stamp_ns)

    def publish_raw(self, payload: bytes, stamp_ns: int | None = None) -> None:
        """rmw_zenoh numbers a publisher's messages from 1, in the order they go out."""
        ts = time.time_ns() if stamp_ns is None else stamp_ns
        with self._lock:
            self.sequence += 1
            attachment = Attachment(self.sequence, ts, self.gid).encode()
            self._zpub.put(payload, attachment=attachment)
            self.published += 1


class RosGraph:
    """One ROS 2 node: `publisher(...)` and `subscription(...)`, then `close()` before the
    session closes (it undeclares everything in reverse order)."""

    def __init__(self, session: zenoh.Session, name: NodeName) -> None:
        self.session = session
        self.name = name
        self._declared: list[_Undeclarable] = []
        self._next_id = name.node_id + 1
        self.tokens: list[str] = []
        self._token(name.node_token())

    def _token(self, key: str) -> None:
        self._declared.append(self.session.liveliness().declare_token(key))
        self.tokens.append(key)

    def _entity_id(self) -> int:
        eid = self._next_id
        self._next_id += 1
        return eid

    def publisher(self, fq_topic: str, type_name: str, qos: Qos) -> RosPublisher:
        rtype = ros_type(type_name)
        key = topic_key(self.name.domain_id, fq_topic, rtype)
        token = self.name.entity_token(self._entity_id(), "MP", fq_topic, rtype, qos)
        reliable = qos.reliability is Reliability.RELIABLE
        options: dict[str, Any] = {
            "congestion_control": zenoh.CongestionControl.DROP,
            "reliability": zenoh.Reliability.RELIABLE
            if reliable
            else zenoh.Reliability.BEST_EFFORT,
        }
        if qos.transient_local:
            options["cache"] = zenoh.ext.CacheConfig(qos.depth)
            options["publisher_detection"] = True
            if reliable:
                options["sample_miss_detection"] = zenoh.ext.MissDetectionConfig(
                    heartbeat=None, sporadic_heartbeat=HEARTBEAT_S
                )
        zpub = zenoh.ext.declare_advanced_publisher(self.session, key, **options)
        self._declared.append(zpub)
        self._token(token)
        return RosPublisher(zpub, key, rtype, token)

    def subscription(
        self,
        fq_topic: str,
        type_name: str,
        qos: Qos,
        loop: asyncio.AbstractEventLoop,
        take: Take,
        refuse: Refuse,
        received: Callable[[str], None],
    ) -> str:
        """Deliver valid messages on `fq_topic` to `take` on `loop`; a wrong type hash, a bad
        attachment or CDR that does not decode go to `refuse`. Returns the expected key."""
        rtype = ros_type(type_name)
        expected = topic_key(self.name.domain_id, fq_topic, rtype)
        token = self.name.entity_token(self._entity_id(), "MS", fq_topic, rtype, qos)

        def on_loop(key: str, payload: bytes, attachment: bytes | None) -> None:
            received(key)
            got_hash = key.rsplit("/", 1)[-1]
            if got_hash != rtype.hash:
                refuse(
                    key,
                    "type_hash",
                    f"{fq_topic} carries {rtype.name} with type hash {got_hash}; "
                    f"expected {rtype.hash} (a different definition of the type)",
                )
                return
            att: Attachment | None = None
            if attachment is not None:
                try:
                    att = Attachment.decode(attachment)
                except AttachmentError as exc:
                    refuse(key, "attachment", str(exc))
                    return
            try:
                message = deserialize(payload, rtype.name)
            except CdrError as exc:
                refuse(key, "cdr", str(exc))
                return
            take(Received(key, message, att))

        def feed(sample: zenoh.Sample) -> None:
            extra = sample.attachment
            call_soon(
                loop,
                on_loop,
                str(sample.key_expr),
                sample.payload.to_bytes(),
                None if extra is None else extra.to_bytes(),
            )

        sub = self.session.declare_subscriber(
            topic_key_any_hash(self.name.domain_id, fq_topic, rtype), feed
        )
        self._declared.append(sub)
        self._token(token)
        return expected

    def close(self) -> None:
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except Exception:  # the session may be gone already
                pass
        self._declared.clear()
