"""A ROS 2 node's presence in a graph on rmw_zenoh: its liveliness tokens and its publishers,
declared on a service's Zenoh session as rmw_zenoh declares them. No rosbags: payloads arrive
as CDR bytes.

Publishers are Zenoh advanced publishers; a TRANSIENT_LOCAL one keeps a cache of `depth` samples,
is detectable by liveliness and sends sporadic heartbeats (500 ms) when RELIABLE, which is how
rmw_zenoh serves late joiners (`rmw_publisher_data.cpp`). Every put carries the rmw attachment.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Protocol

import zenoh
import zenoh.ext

from services.rmw.attachment import Attachment, gid_of
from services.rmw.names import EntityKind, NodeName, Qos, Reliability, topic_key
from services.rmw.rostype import RosType

#: rmw_zenoh's SAMPLE_MISS_DETECTION_HEARTBEAT_PERIOD for RELIABLE + TRANSIENT_LOCAL publishers.
HEARTBEAT_S = 0.5


class Undeclarable(Protocol):
    def undeclare(self) -> None: ...


class RosPublisher:
    """Puts CDR with rmw_zenoh's attachment; counts what it published. Thread-safe."""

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

    def publish_raw(self, payload: bytes, stamp_ns: int | None = None) -> None:
        """rmw_zenoh numbers a publisher's messages from 1, in the order they go out."""
        ts = time.time_ns() if stamp_ns is None else stamp_ns
        with self._lock:
            self.sequence += 1
            attachment = Attachment(self.sequence, ts, self.gid).encode()
            self._zpub.put(payload, attachment=attachment)
            self.published += 1


class RmwNode:
    """One ROS 2 node: `publisher(...)`, then `close()` before the session closes (it
    undeclares everything in reverse order)."""

    def __init__(self, session: zenoh.Session, name: NodeName) -> None:
        self.session = session
        self.name = name
        self._declared: list[Undeclarable] = []
        self._next_id = name.node_id + 1
        self.tokens: list[str] = []
        self.token(name.node_token())

    def token(self, key: str) -> None:
        """Declare a liveliness token the graph sees until `close()`."""
        self.keep(self.session.liveliness().declare_token(key))
        self.tokens.append(key)

    def keep(self, entity: Undeclarable) -> None:
        """Undeclare `entity` with the node."""
        self._declared.append(entity)

    def entity_token(self, kind: EntityKind, fq_topic: str, rtype: RosType, qos: Qos) -> str:
        """The next entity id's token: ids count up from the node's own, as rmw_zenoh's do."""
        eid = self._next_id
        self._next_id += 1
        return self.name.entity_token(eid, kind, fq_topic, rtype, qos)

    def publisher(self, fq_topic: str, rtype: RosType, qos: Qos) -> RosPublisher:
        key = topic_key(self.name.domain_id, fq_topic, rtype)
        token = self.entity_token("MP", fq_topic, rtype, qos)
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
        self.keep(zpub)
        self.token(token)
        return RosPublisher(zpub, key, rtype, token)

    def close(self) -> None:
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except Exception:  # the session may be gone already
                pass
        self._declared.clear()
