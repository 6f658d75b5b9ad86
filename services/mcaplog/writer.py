"""Write Zenoh samples to an MCAP file in deixis's layout (see `services.mcaplog.layout`).

Chunks are compressed (zstd by default, lz4 or none on request) and the file is finished with
its summary and indexes by `close()`; a file whose writer died keeps every complete chunk, and
`services.mcaplog.reader` reads those back.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import BinaryIO, Literal

import mcap.writer
import zstandard
from mcap.writer import CompressionType, Writer

from services.mcaplog.layout import (
    PROFILE,
    SCHEMA_ENCODING,
    ZENOH_ENCODING,
    channel_spec,
    load_schemas,
    schema_text,
    stamp_of,
)

Compression = Literal["zstd", "lz4", "none"]
COMPRESSIONS: dict[str, CompressionType] = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
#: Bytes of messages per chunk before it is compressed and written (one frame is ~1.5 MB).
CHUNK_SIZE = 4 * 1024 * 1024
LIBRARY = "deixis"
#: zstd level of the chunks. mcap 1.6's Writer calls zstandard's module-level `compress` (level
#: 3): 49 MB/s on this machine's RGB-D frames, ratio 0.60, when 30 fps of 640x480 colour and
#: depth are 46 MB/s. Level 1 compresses them at ~180 MB/s, ratio 0.70.
ZSTD_LEVEL = 1


class _ZstdAtLevel:
    """What mcap.writer needs of the `zstandard` module (its `compress`), at ZSTD_LEVEL; one
    compressor per thread (a ZstdCompressor is not thread-safe)."""

    def __init__(self, level: int) -> None:
        self.level = level
        self._local = threading.local()

    def compress(self, data: bytes) -> bytes:
        compressor: zstandard.ZstdCompressor | None = getattr(self._local, "compressor", None)
        if compressor is None:
            compressor = self._local.compressor = zstandard.ZstdCompressor(level=self.level)
        return compressor.compress(data)


# The Writer looks the module up at each chunk; nothing else in deixis writes MCAP with it.
mcap.writer.zstandard = _ZstdAtLevel(ZSTD_LEVEL)  # type: ignore[attr-defined,assignment]


class McapLogWriter:
    """One recording being written. Not thread-safe: one writer thread owns it."""

    def __init__(self, path: str | Path, compression: Compression = "zstd") -> None:
        self.path = Path(path)
        load_schemas()
        self._file: BinaryIO = self.path.open("wb")
        self._writer = Writer(
            self._file, chunk_size=CHUNK_SIZE, compression=COMPRESSIONS[compression]
        )
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._sequence: dict[int, int] = {}
        self.messages = 0
        self.payload_bytes = 0
        self._closed = False

    def write(
        self, key: str, encoding: str, payload: bytes, log_time_ns: int, stamp: float | None = None
    ) -> None:
        """One sample: log time = when it was received; publish time = its own `stamp` (read
        from the payload when not given), else the log time."""
        channel = self._channel(key, encoding)
        if stamp is None:
            stamp = stamp_of(payload, encoding)
        publish_ns = round(stamp * 1e9) if stamp is not None else log_time_ns
        seq = self._sequence[channel] = self._sequence[channel] + 1
        self._writer.add_message(
            channel, log_time=log_time_ns, data=payload, publish_time=publish_ns, sequence=seq
        )
        self.messages += 1
        self.payload_bytes += len(payload)

    def bytes_written(self) -> int:
        """Bytes in the file so far (compressed chunks; the open chunk is not counted)."""
        return self._file.tell()

    def close(self) -> None:
        """Finish the file (last chunk, summary, indexes, footer); safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()  # type: ignore[no-untyped-call]
        finally:
            self._file.close()

    def _channel(self, key: str, encoding: str) -> int:
        found = self._channels.get((key, encoding))
        if found is not None:
            return found
        spec = channel_spec(key, encoding)
        schema_id = 0
        if spec.schema_name is not None:
            schema_id = self._schemas.get(spec.schema_name, 0)
            if not schema_id:
                schema_id = self._writer.register_schema(
                    f"deixis.{spec.schema_name}",
                    SCHEMA_ENCODING,
                    schema_text(spec.schema_name),
                )
                self._schemas[spec.schema_name] = schema_id
        channel = self._writer.register_channel(
            spec.topic,
            spec.message_encoding,
            schema_id=schema_id,
            metadata={ZENOH_ENCODING: spec.zenoh_encoding},
        )
        self._channels[(key, encoding)] = channel
        self._sequence[channel] = 0
        return channel

    def __enter__(self) -> McapLogWriter:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()
