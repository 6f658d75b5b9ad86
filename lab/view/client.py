"""A Foxglove WebSocket client (`foxglove.sdk.v1`): the channels a server advertises, a
subscription to some of them, and their messages decoded with the schema the server sent.

What a viewer does, without a viewer: the bench connects one to load the server as Foxglove
would, the screenshot renders the scene it receives, and the tests check what a viewer gets.
Needs `websockets`; protobuf channels are decoded with `google.protobuf` (onnxruntime's
dependency) from the FileDescriptorSet in the advertisement, JSON channels with `json`.
"""

from __future__ import annotations

import asyncio
import base64
import json
import struct
import time
from collections.abc import AsyncIterator, Iterable
from dataclasses import dataclass
from typing import Any

import websockets
from google.protobuf import (  # type: ignore[import-untyped]
    descriptor_pb2,
    descriptor_pool,
    message_factory,
)
from google.protobuf.message import Message as ProtoMessage  # type: ignore[import-untyped]

SUBPROTOCOL = "foxglove.sdk.v1"
#: Binary server opcodes: 1 = message data (u8 op, u32 subscription id, u64 log time ns, payload).
MESSAGE_DATA = 1
_HEADER = struct.Struct("<BIQ")


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    topic: str
    encoding: str
    schema_name: str
    schema_encoding: str
    schema: str


@dataclass(frozen=True)
class Received:
    topic: str
    log_time_ns: int
    payload: bytes
    arrived: float  # time.time() here


class Decoder:
    """One channel's messages -> Python objects, by the schema its advertisement carries."""

    def __init__(self, channel: ChannelInfo) -> None:
        self.channel = channel
        self._cls: type[ProtoMessage] | None = None
        if channel.encoding == "protobuf":
            fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel.schema))
            pool = descriptor_pool.DescriptorPool()
            pending = list(fds.file)
            while pending:  # dependencies first, whatever order the set lists them in
                added = []
                for f in pending:
                    try:
                        pool.Add(f)
                        added.append(f)
                    except TypeError:
                        continue
                if not added:
                    raise ValueError(f"{channel.topic}: schema files do not resolve")
                pending = [f for f in pending if f not in added]
            desc = pool.FindMessageTypeByName(channel.schema_name)
            self._cls = message_factory.GetMessageClass(desc)
        elif channel.encoding != "json":
            raise ValueError(f"{channel.topic}: cannot decode {channel.encoding!r}")

    def decode(self, payload: bytes) -> Any:
        if self._cls is None:
            return json.loads(payload)
        return self._cls.FromString(payload)


class FoxgloveClient:
    """`async with FoxgloveClient(url) as c:` then `await c.wait_for(topics)`,
    `await c.subscribe(topics)` and `async for m in c.messages()`."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.channels: dict[str, ChannelInfo] = {}
        self.server_info: dict[str, Any] = {}
        self._subs: dict[int, str] = {}
        self._ws: Any = None
        self._queue: asyncio.Queue[Received] = asyncio.Queue()
        self._advertised = asyncio.Event()
        self._reader: asyncio.Task[None] | None = None
        self.bytes_received = 0

    async def __aenter__(self) -> FoxgloveClient:
        self._ws = await websockets.connect(
            self.url, subprotocols=[websockets.Subprotocol(SUBPROTOCOL)], max_size=None
        )
        self._reader = asyncio.create_task(self._read())
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._reader is not None:
            self._reader.cancel()
            await asyncio.gather(self._reader, return_exceptions=True)
        await self._ws.close()

    @property
    def subprotocol(self) -> str | None:
        return str(self._ws.subprotocol) if self._ws.subprotocol else None

    async def _read(self) -> None:
        async for frame in self._ws:
            if isinstance(frame, str):
                self._control(json.loads(frame))
            elif frame and frame[0] == MESSAGE_DATA:
                self.bytes_received += len(frame)
                _, sub, log_time = _HEADER.unpack_from(frame)
                topic = self._subs.get(sub)
                if topic is not None:
                    self._queue.put_nowait(
                        Received(topic, log_time, bytes(frame[_HEADER.size :]), time.time())
                    )

    def _control(self, msg: dict[str, Any]) -> None:
        op = msg.get("op")
        if op == "serverInfo":
            self.server_info = msg
        elif op == "advertise":
            for c in msg["channels"]:
                self.channels[c["topic"]] = ChannelInfo(
                    c["id"],
                    c["topic"],
                    c["encoding"],
                    c.get("schemaName", ""),
                    c.get("schemaEncoding", ""),
                    c.get("schema", ""),
                )
            self._advertised.set()
        elif op == "unadvertise":
            gone = set(msg.get("channelIds", []))
            self.channels = {t: c for t, c in self.channels.items() if c.id not in gone}

    async def wait_for(self, topics: Iterable[str], timeout_s: float = 10.0) -> bool:
        """Until every topic is advertised (True) or the timeout (False)."""
        want = set(topics)
        deadline = time.monotonic() + timeout_s
        while not want <= set(self.channels):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self._advertised.clear()
            try:
                await asyncio.wait_for(self._advertised.wait(), remaining)
            except TimeoutError:
                return False
        return True

    async def subscribe(self, topics: Iterable[str]) -> None:
        subs = []
        for topic in topics:
            sid = len(self._subs) + 1
            self._subs[sid] = topic
            subs.append({"id": sid, "channelId": self.channels[topic].id})
        await self._ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def decoder(self, topic: str) -> Decoder:
        return Decoder(self.channels[topic])

    async def messages(self) -> AsyncIterator[Received]:
        while True:
            yield await self._queue.get()

    async def next_message(self, timeout_s: float) -> Received | None:
        try:
            return await asyncio.wait_for(self._queue.get(), timeout_s)
        except TimeoutError:
            return None
