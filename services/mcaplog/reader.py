"""Read a deixis MCAP recording back, in file order, without trusting its summary.

The data section is read sequentially (a recording whose writer died has no summary or index),
every chunk's CRC checked. Whatever is wrong with a file (truncated, corrupt bytes, not MCAP at
all) is one `RecordingError` naming the file and the byte offset of the record that failed,
raised only after every good message before that record was yielded.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import EndOfFile, InvalidMagic
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk

from services.mcaplog.layout import UNSPECIFIED, ZENOH_ENCODING

#: Records larger than this are taken for corruption (a frame is ~1.5 MB, a chunk a few MB).
RECORD_LIMIT = 1 << 30


class RecordingError(Exception):
    """A recording that cannot be read (further): `path`, the byte `offset` and the reason."""

    def __init__(self, path: Path, offset: int, reason: str) -> None:
        super().__init__(f"{path}: {reason} (at byte {offset})")
        self.path = path
        self.offset = offset
        self.reason = reason


@dataclass(frozen=True, slots=True)
class RecordedSample:
    """One recorded Zenoh sample."""

    key: str
    encoding: str
    payload: bytes
    log_time_ns: int  # when the recorder received it (Unix epoch ns)
    publish_time_ns: int  # the sample's own stamp when it had one, else the log time


class _Channels:
    """Channel id -> (key, Zenoh encoding), as the channel records arrive."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.by_id: dict[int, tuple[str, str]] = {}

    def add(self, channel: Channel) -> None:
        encoding = channel.metadata.get(ZENOH_ENCODING)
        if encoding is None:  # not written by deixis: the message encoding is all there is
            encoding = "" if channel.message_encoding == UNSPECIFIED else channel.message_encoding
        self.by_id[channel.id] = (channel.topic, encoding)

    def sample(self, message: Message, offset: int) -> RecordedSample:
        found = self.by_id.get(message.channel_id)
        if found is None:
            raise RecordingError(
                self.path, offset, f"message on unknown channel {message.channel_id}"
            )
        key, encoding = found
        return RecordedSample(
            key, encoding, bytes(message.data), message.log_time, message.publish_time
        )


def read_samples(path: str | Path) -> Iterator[RecordedSample]:
    """Every sample of the recording in file order (the order it was received in)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        handle = path.open("rb")
    except OSError as exc:
        raise RecordingError(path, 0, f"cannot open: {exc.strerror or exc}") from exc
    with handle:
        channels = _Channels(path)
        reader = StreamReader(handle, emit_chunks=True, record_size_limit=RECORD_LIMIT)
        records = reader.records
        start = 0
        while True:
            start = handle.tell()
            try:
                record = next(records)
            except StopIteration:
                return
            except Exception as exc:
                raise _failure(path, start, size, exc) from exc
            if isinstance(record, Chunk):
                yield from _chunk_samples(path, record, start, channels)
            elif isinstance(record, Channel):
                channels.add(record)
            elif isinstance(record, Message):
                yield channels.sample(record, start)
            elif isinstance(record, DataEnd | Footer):
                return  # the summary after it repeats what was read; it may be missing
            # schemas, indexes, statistics, metadata: nothing a sample needs


def _chunk_samples(
    path: Path, chunk: Chunk, offset: int, channels: _Channels
) -> Iterator[RecordedSample]:
    try:
        inner = breakup_chunk(chunk, validate_crc=True)
    except Exception as exc:
        raise RecordingError(path, offset, f"corrupt chunk: {_reason(exc)}") from exc
    for record in inner:
        if isinstance(record, Channel):
            channels.add(record)
        elif isinstance(record, Message):
            yield channels.sample(record, offset)
        elif not isinstance(record, Schema):
            raise RecordingError(path, offset, f"unexpected {type(record).__name__} in a chunk")


def _failure(path: Path, offset: int, size: int, exc: Exception) -> RecordingError:
    if offset == 0 and (isinstance(exc, InvalidMagic) or size < MAGIC_SIZE):
        return RecordingError(path, 0, "not an MCAP file (its first bytes are not MCAP's magic)")
    if isinstance(exc, EndOfFile):
        if offset >= size:
            return RecordingError(
                path, offset, "truncated: the file ends before its data-end record"
            )
        return RecordingError(path, offset, "truncated: the file ends inside a record")
    return RecordingError(path, offset, f"corrupt record: {_reason(exc)}")


def _reason(exc: BaseException) -> str:
    if isinstance(exc, zlib.error):
        return f"zlib: {exc}"
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def recorded_keys(path: str | Path) -> list[str] | None:
    """The keys of a finished recording, from its summary (no message is read); None when the
    file has no readable summary (a recorder that died, a truncated copy)."""
    from mcap.reader import make_reader

    try:
        with Path(path).open("rb") as f:
            summary = make_reader(f).get_summary()
    except Exception:  # a damaged end: the caller reads the data section instead
        return None
    if summary is None:
        return None
    return sorted({c.topic for c in summary.channels.values()})
