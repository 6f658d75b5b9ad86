"""What a service does on Zenoh, declared in code: every key it subscribes, publishes, queries,
serves and holds liveliness tokens on, with message types and queue policies.

Each service package has a `manifest.py` with its `MANIFEST`. The README key tables, the Zenoh
access-control example and `schemas/manifest.json` are rendered from them (`deixis schema`), and
`Node` checks each declaration against its service's manifest (a mismatch is logged and counted),
so the manifest cannot drift from the code unnoticed. Pure: no Zenoh here.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Literal

from schemas.action import (
    CancelRequest,
    CancelResponse,
    GoalFeedback,
    GoalRequest,
    GoalResponse,
    GoalStatusArray,
    ResultRequest,
    ResultResponse,
)
from schemas.base import Message
from schemas.robot import RobotFrame
from schemas.status import ServiceStatus
from schemas.workspace import Workspace


class Policy(StrEnum):
    """LATEST keeps only the newest message (frames, keypoints); FIFO keeps order (commands)."""

    LATEST = "latest"
    FIFO = "fifo"


Role = Literal["subscribe", "publish", "query", "serve", "token", "watch_tokens", "query_tokens"]

#: What each role is on Zenoh (the JSON document carries this too).
ROLES: dict[Role, str] = {
    "subscribe": "declare_subscriber: samples on the key",
    "publish": "declare_publisher + put",
    "query": "get: queries the key, gathers the replies",
    "serve": "declare_queryable: answers queries on the key",
    "token": "liveliness token, alive while the process is",
    "watch_tokens": "liveliness subscriber: tokens appearing and vanishing",
    "query_tokens": "liveliness get: the tokens alive now",
}

#: Placeholders of key templates; each stands for one key chunk (`schemas/keys.py`).
PLACEHOLDERS: dict[str, str] = {
    "cell": "the cell name (`cell`)",
    "cam": "a camera id (`camera.id`)",
    "hand": "left or right",
    "mode": "a pointer mode (`pointer.modes`: deixis, reference)",
    "strategy": "a snap strategy name (`snap.strategies`)",
    "variant": "a second snap instance's name (`snap.variant`)",
    "service": "a service's instance name (`deixis run SERVICE --name NAME`)",
    "instance": "a process instance (host-pid)",
}

_CHUNK = r"[A-Za-z0-9_.\-]+"
_PLACEHOLDER = re.compile(r"^\{([a-z]+)\}$")


@dataclass(frozen=True)
class KeyUse:
    """One key a service uses, and how.

    `policy`/`queue` are a subscription's queue: `queue` is its size (1 for LATEST) or the
    setting that sets it (`pointer.frame_ring`); no policy is a callback subscription (no queue).
    `request` is a query's payload type, `inner` the goal, feedback or result type an action
    envelope carries, `encoding` a raw payload's encoding (no message). `when` says under which
    settings the key is used ("" = always). `exclusive`: only this service's ACL user may put it.
    """

    role: Role
    template: str
    message: type[Message] | None = None
    policy: Policy | None = None
    queue: int | str | None = None
    request: type[Message] | None = None
    inner: type[Message] | None = None
    encoding: str | None = None
    when: str = ""
    note: str = ""
    exclusive: bool = False
    stream: bool = False

    def __post_init__(self) -> None:
        where = f"{self.role} {self.template}"
        if self.role not in ROLES:
            raise ValueError(f"{where}: role must be one of {', '.join(ROLES)}")
        chunks = self.template.split("/")
        if chunks[:2] != ["deixis", "{cell}"]:
            raise ValueError(f"{where}: a key template starts with deixis/{{cell}}/")
        for c in chunks:
            m = _PLACEHOLDER.match(c)
            if m and m.group(1) not in PLACEHOLDERS:
                raise ValueError(f"{where}: unknown placeholder {c}")
            if not m and c != "*" and not re.fullmatch(r"@?" + _CHUNK, c):
                raise ValueError(f"{where}: {c!r} is not a key chunk or a placeholder")
        if self.role != "subscribe" and (self.policy is not None or self.queue is not None):
            raise ValueError(f"{where}: only a subscription has a queue")
        if self.policy is Policy.LATEST and self.queue != 1:
            raise ValueError(f"{where}: a latest-only queue holds 1")
        if self.policy is Policy.FIFO and self.queue is None:
            raise ValueError(f"{where}: a FIFO queue needs its size")
        if self.exclusive and self.role != "publish":
            raise ValueError(f"{where}: only a publication can be exclusive")
        if self.stream and self.role != "subscribe":
            raise ValueError(f"{where}: only a subscription is a required stream")

    @property
    def key_expr(self) -> str:
        """The template with every placeholder a `*`: the keys of any cell, as ACL rules say."""
        return "/".join("*" if _PLACEHOLDER.match(c) else c for c in self.template.split("/"))

    def pattern(self, cell: str | None = None) -> re.Pattern[str]:
        """A regex of the concrete keys (of `cell`, or of any cell)."""
        parts = []
        for c in self.template.split("/"):
            m = _PLACEHOLDER.match(c)
            if m is None:
                parts.append(re.escape(c))
            elif m.group(1) == "cell" and cell is not None:
                parts.append(re.escape(cell))
            elif m.group(1) == "hand":
                parts.append("(?:left|right)")
            else:
                parts.append(_CHUNK)
        return re.compile("/".join(parts))

    def queue_size(self, settings: object | None) -> int | None:
        """The queue size, a setting's value looked up in `settings` (None without settings)."""
        if not isinstance(self.queue, str):
            return self.queue
        if settings is None:
            return None
        value: Any = settings
        for part in self.queue.split("."):
            value = getattr(value, part)
        return int(value)

    def matches(self, d: Declared, cell: str | None = None, settings: object | None = None) -> bool:
        """Whether declaration `d` is this use: role, key, and what `d` knows of its message
        and queue (a publisher's message is known from its first put)."""
        if d.role != self.role or not self.pattern(cell).fullmatch(d.key):
            return False
        if d.message is not None and (
            self.message is None or d.message != self.message.schema_name
        ):
            return False
        if self.role == "subscribe":
            if d.policy != self.policy:
                return False
            size = self.queue_size(settings)
            if size is not None and d.queue != size:
                return False
        return True

    def to_json(self) -> dict[str, Any]:
        def name(cls: type[Message] | None) -> str | None:
            return None if cls is None else cls.schema_name

        encoding = self.encoding
        if self.message is not None:
            encoding = f"application/msgpack;{self.message.schema_id()}"
        return {
            "role": self.role,
            "key": self.template,
            "key_expr": self.key_expr,
            "message": name(self.message),
            "encoding": encoding,
            "request": name(self.request),
            "inner": name(self.inner),
            "policy": None if self.policy is None else self.policy.value,
            "queue": self.queue,
            "when": self.when,
            "note": self.note,
            "exclusive": self.exclusive,
            "stream": self.stream,
        }


@dataclass(frozen=True)
class Declared:
    """What a node really declared: role, concrete key, and what it knows of message and queue."""

    role: Role
    key: str
    message: str | None = None
    policy: Policy | None = None
    queue: int | None = None

    def to_text(self) -> str:
        """One JSON line (the node's debug log carries it, tests read it back)."""
        data: dict[str, Any] = {"role": self.role, "key": self.key}
        if self.message is not None:
            data["message"] = self.message
        if self.policy is not None:
            data["policy"] = self.policy.value
        if self.queue is not None:
            data["queue"] = self.queue
        return json.dumps(data, sort_keys=True)

    @classmethod
    def from_text(cls, text: str) -> Declared:
        data = json.loads(text)
        policy = data.get("policy")
        return cls(
            data["role"],
            data["key"],
            data.get("message"),
            None if policy is None else Policy(policy),
            data.get("queue"),
        )


@dataclass(frozen=True)
class Manifest:
    """A service's (or a command-line tool's) uses of Zenoh; `acl_user` is the user it logs in
    as under the access-control example (`deploy/zenoh/acl/`)."""

    service: str
    summary: str
    uses: tuple[KeyUse, ...]
    kind: Literal["service", "tool"] = "service"
    acl_user: str = "cell"

    def __post_init__(self) -> None:
        seen: set[tuple[str, str]] = set()
        for use in self.uses:
            slot = (use.role, use.template)
            if slot in seen:
                raise ValueError(f"manifest {self.service}: {use.role} {use.template} twice")
            seen.add(slot)

    def match(
        self, d: Declared, cell: str | None = None, settings: object | None = None
    ) -> KeyUse | None:
        """The use that declaration `d` is, or None: the key is missing from the manifest."""
        return next((u for u in self.uses if u.matches(d, cell, settings)), None)

    def to_json(self) -> dict[str, Any]:
        return {
            "service": self.service,
            "kind": self.kind,
            "summary": self.summary,
            "acl_user": self.acl_user,
            "uses": [u.to_json() for u in self.uses],
        }


# --- uses many services share ------------------------------------------------------------------


def announced() -> tuple[KeyUse, ...]:
    """What every service's node declares (tools run with `announce=False` and have neither)."""
    return (
        KeyUse(
            "publish",
            "deixis/{cell}/status/{service}",
            ServiceStatus,
            note="counters, every status_interval_s",
        ),
        KeyUse(
            "token", "deixis/{cell}/@alive/{service}/{instance}", note="one per running service"
        ),
        KeyUse(
            "query_tokens",
            "deixis/{cell}/@alive/{service}/*",
            note="at start: another instance of this name is refused",
        ),
        KeyUse(
            "watch_tokens",
            "deixis/{cell}/@alive/{service}/*",
            note="a twin that started at the same moment",
        ),
    )


def _follows(
    key: str, message: type[Message], serves: str, note: str, query: str, when: str = ""
) -> tuple[KeyUse, ...]:
    """What a `Follower` (services/workspace/follower.py) declares: it serves the value in use,
    takes new ones published on the key (`note`: what it does with one) and asks once."""
    return (
        KeyUse("serve", key, message, note=serves),
        KeyUse("subscribe", key, message, Policy.FIFO, 16, note=note),
        KeyUse("query", key, message, when=when, note=query),
    )


def follows_workspace(note: str = "a calibrator's new table") -> tuple[KeyUse, ...]:
    """What a service that follows the workspace live (`LiveWorkspace`, `follow`) declares."""
    return _follows(
        "deixis/{cell}/workspace",
        Workspace,
        "the workspace in use",
        note,
        "at start, until one answers",
        when="no workspace.file or workspace.corners",
    )


def follows_robot_frame(note: str) -> tuple[KeyUse, ...]:
    """What a service that follows the robot frame live (`LiveRobotFrame`) declares."""
    return _follows(
        "deixis/{cell}/robot/frame",
        RobotFrame,
        "the robot frame in use, once known",
        note,
        "once at start, when robot.file gives none",
    )


def action_server(
    prefix: str,
    goal: type[Message],
    feedback: type[Message],
    result: type[Message],
    when: str = "",
) -> tuple[KeyUse, ...]:
    """The `_action/...` keys an ActionServer on `prefix` declares
    (`services/runtime/actions/server.py`)."""
    a = f"{prefix}/_action"
    return (
        KeyUse("serve", f"{a}/send_goal", GoalResponse, request=GoalRequest, inner=goal, when=when),
        KeyUse("serve", f"{a}/cancel_goal", CancelResponse, request=CancelRequest, when=when),
        KeyUse(
            "serve",
            f"{a}/get_result",
            ResultResponse,
            request=ResultRequest,
            inner=result,
            when=when,
        ),
        KeyUse("publish", f"{a}/feedback", GoalFeedback, inner=feedback, when=when),
        KeyUse("publish", f"{a}/status", GoalStatusArray, when=when),
        KeyUse("token", f"{a}/alive/{{instance}}", when=when, note="goals are LOST when it goes"),
    )


def action_client(
    prefix: str,
    goal: type[Message],
    feedback: type[Message],
    result: type[Message],
    when: str = "",
) -> tuple[KeyUse, ...]:
    """The keys an ActionClient of `prefix` uses (`services/runtime/actions/client.py`)."""
    a = f"{prefix}/_action"
    return (
        KeyUse("query", f"{a}/send_goal", GoalResponse, request=GoalRequest, inner=goal, when=when),
        KeyUse("query", f"{a}/cancel_goal", CancelResponse, request=CancelRequest, when=when),
        KeyUse(
            "query",
            f"{a}/get_result",
            ResultResponse,
            request=ResultRequest,
            inner=result,
            when=when,
        ),
        KeyUse("subscribe", f"{a}/feedback", GoalFeedback, inner=feedback, when=when),
        KeyUse("subscribe", f"{a}/status", GoalStatusArray, when=when),
        KeyUse("watch_tokens", f"{a}/alive/{{instance}}", when=when, note="the server's token"),
        KeyUse("query_tokens", f"{a}/alive/*", when=when, note="is a server there?"),
        # A goal's result poll that goes unanswered asks after that goal's own server.
        KeyUse(
            "query_tokens", f"{a}/alive/{{instance}}", when=when, note="is the goal's server there?"
        ),
    )


# --- rendering ---------------------------------------------------------------------------------


def document(manifests: list[Manifest]) -> dict[str, Any]:
    """All manifests as one JSON document (`schemas/manifest.json`)."""
    return {
        "description": "The keys each deixis service and tool uses on Zenoh (services/*/manifest.py)",
        "roles": dict(ROLES),
        "placeholders": dict(PLACEHOLDERS),
        "services": [m.to_json() for m in manifests],
    }


def _message_cell(u: KeyUse) -> str:
    if u.role in ("token", "watch_tokens", "query_tokens"):
        return "liveliness token"
    if u.message is None:
        return f"raw `{u.encoding}`" if u.encoding else "any"
    text = u.message.schema_name
    if u.request is not None:
        text = f"{u.request.schema_name} → {text}"
    if u.inner is not None:
        text += f" ({u.inner.schema_name})"
    return text


def _queue_cell(u: KeyUse) -> str:
    if u.role != "subscribe":
        return ""
    if u.policy is None:
        return "callback"
    if u.policy is Policy.LATEST:
        return "latest"
    size = f"`{u.queue}`" if isinstance(u.queue, str) else str(u.queue)
    return f"fifo {size}"


def readme_table(manifest: Manifest) -> str:
    """The markdown key table of a service's README."""
    lines = ["| role | key | message | queue | notes |", "|---|---|---|---|---|"]
    for u in manifest.uses:
        notes = "; ".join(x for x in (f"when {u.when}" if u.when else "", u.note) if x)
        if u.exclusive:
            notes = "; ".join(x for x in (notes, f"only user `{manifest.acl_user}` may put") if x)
        lines.append(
            f"| {u.role} | `{u.template}` | {_message_cell(u)} | {_queue_cell(u)} | {notes} |"
        )
    return "\n".join(lines) + "\n"
