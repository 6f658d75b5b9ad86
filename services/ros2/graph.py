"""The ros2 service's node in a ROS 2 graph on rmw_zenoh: `services/rmw/graph.py`'s tokens and
publishers, with rosbags messages and subscriptions. A subscription listens on every type hash
of its topic, so a publisher with another definition of the type is seen and refused, by name,
instead of silently not matching.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from services.rmw.attachment import Attachment, AttachmentError
from services.rmw.graph import RmwNode, RosPublisher
from services.rmw.names import Qos, topic_key, topic_key_any_hash
from services.ros2.types import CdrError, deserialize, ros_type, serialize
from services.runtime.bridge import call_soon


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


def publish(pub: RosPublisher, message: Any, stamp_ns: int | None = None) -> None:
    """Serialise a rosbags message to CDR and put it."""
    pub.publish_raw(serialize(message, pub.type.name), stamp_ns)


class RosGraph(RmwNode):
    """The ros2 service's node: rmw's publishers (by type name) and subscriptions."""

    def typed_publisher(self, fq_topic: str, type_name: str, qos: Qos) -> RosPublisher:
        return self.publisher(fq_topic, ros_type(type_name), qos)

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
        token = self.entity_token("MS", fq_topic, rtype, qos)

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
        self.keep(sub)
        self.token(token)
        return expected
