"""rmw_zenoh's names on Zenoh: data keys, liveliness tokens and their QoS strings. Pure.

As ros2/rmw_zenoh `docs/design.md` and `liveliness_utils.cpp` build them:
- data key `<domain>/<fully qualified topic, slashes stripped at both ends>/<DDS type>/<RIHS01>`;
- node token `@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<node>`;
- entity token `@ros2_lv/<domain>/<zid>/<nid>/<id>/MP|MS/<enclave>/<namespace>/<node>/<topic>/
  <DDS type>/<RIHS01>/<qos>`, where a mangled name has every `/` replaced by `%`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Literal

from services.rmw.rostype import RosType

ADMIN_SPACE = "@ros2_lv"
EntityKind = Literal["MP", "MS"]


class Reliability(IntEnum):
    """rmw_qos_reliability_policy_e."""

    RELIABLE = 1
    BEST_EFFORT = 2


class Durability(IntEnum):
    """rmw_qos_durability_policy_e."""

    TRANSIENT_LOCAL = 1
    VOLATILE = 2


class History(IntEnum):
    """rmw_qos_history_policy_e."""

    KEEP_LAST = 1
    KEEP_ALL = 2


#: rmw_zenoh's defaults (`qos.cpp`): a policy equal to its default is left out of the string.
DEFAULT_RELIABILITY = Reliability.RELIABLE
DEFAULT_DURABILITY = Durability.VOLATILE
DEFAULT_HISTORY = History.KEEP_LAST
DEFAULT_DEPTH = 42


@dataclass(frozen=True)
class Qos:
    """The QoS policies the node sets; deadline, lifespan and liveliness stay rmw_zenoh's
    defaults (infinite, automatic), which it leaves empty in the string."""

    reliability: Reliability = Reliability.RELIABLE
    durability: Durability = Durability.VOLATILE
    history: History = History.KEEP_LAST
    depth: int = 10

    @property
    def transient_local(self) -> bool:
        return self.durability is Durability.TRANSIENT_LOCAL

    def to_keyexpr(self) -> str:
        """`qos_to_keyexpr`: `rel:dur:hist,depth:dl_s,dl_ns:ls_s,ls_ns:lv,lv_s,lv_ns`."""

        def part(value: int, default: int) -> str:
            return "" if value == default else str(int(value))

        return (
            f"{part(self.reliability, DEFAULT_RELIABILITY)}:"
            f"{part(self.durability, DEFAULT_DURABILITY)}:"
            f"{part(self.history, DEFAULT_HISTORY)},{part(self.depth, DEFAULT_DEPTH)}:"
            ",:,:,,"
        )


#: ROS 2's default for a publisher or subscription (rclcpp's `QoS(10)`).
DEFAULT_QOS = Qos()
#: What tf2's static broadcaster and listeners use on /tf_static.
TF_STATIC_QOS = Qos(durability=Durability.TRANSIENT_LOCAL, depth=1)


def resolve(name: str, namespace: str) -> str:
    """The fully qualified name: absolute names as they are, relative ones under `namespace`."""
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def mangle(name: str) -> str:
    """`liveliness::mangle_name`: every `/` becomes `%`."""
    return name.replace("/", "%")


def topic_key(domain_id: int, fq_topic: str, rtype: RosType) -> str:
    """The data key a message on `fq_topic` is put on."""
    return f"{domain_id}/{fq_topic.strip('/')}/{rtype.dds_name}/{rtype.hash}"


def topic_key_any_hash(domain_id: int, fq_topic: str, rtype: RosType) -> str:
    """The topic's keys for every type hash: a subscription sees (and refuses) a wrong one."""
    return f"{domain_id}/{fq_topic.strip('/')}/{rtype.dds_name}/*"


@dataclass(frozen=True)
class NodeName:
    """Who the node is in the graph; `zid` is its Zenoh session's id as Zenoh prints it."""

    domain_id: int
    zid: str
    namespace: str
    name: str
    enclave: str = "/"
    node_id: int = 0

    def _prefix(self, entity_id: int, kind: str) -> str:
        return (
            f"{ADMIN_SPACE}/{self.domain_id}/{self.zid}/{self.node_id}/{entity_id}/{kind}/"
            f"{mangle(self.enclave)}/{mangle(self.namespace)}/{mangle(self.name)}"
        )

    def node_token(self) -> str:
        return self._prefix(self.node_id, "NN")

    def entity_token(
        self, entity_id: int, kind: EntityKind, fq_topic: str, rtype: RosType, qos: Qos
    ) -> str:
        """A publisher's (MP) or a subscription's (MS) token on `fq_topic`."""
        return (
            f"{self._prefix(entity_id, kind)}/{mangle(fq_topic)}/{mangle(rtype.dds_name)}/"
            f"{mangle(rtype.hash)}/{qos.to_keyexpr()}"
        )


def graph_key(domain_id: int) -> str:
    """Every token of a domain (what rmw_zenoh's graph cache subscribes to)."""
    return f"{ADMIN_SPACE}/{domain_id}/**"
