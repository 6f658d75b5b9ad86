"""services.mcaplog: what goes in comes out (keys, encodings, bytes, times, order), the file is
MCAP as other readers see it, and damage is one RecordingError naming the file and offset."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from mcap.reader import make_reader

from schemas.codec import encode
from schemas.examples import example_messages
from services.mcaplog.layout import MSGPACK_ENCODING, ZENOH_ENCODING, channel_spec, stamp_of
from services.mcaplog.reader import RecordingError, read_samples
from services.mcaplog.writer import McapLogWriter

T0 = 1_765_000_000_000_000_000


def _samples() -> list[tuple[str, str, bytes]]:
    out = []
    for msg in example_messages():
        payload, enc = encode(msg)
        out.append((f"deixis/demo/ex/{type(msg).__name__}", enc, payload))
    out.append(("deixis/demo/pointer/cam0/projection", "image/jpeg", b"\xff\xd8\xff jpeg"))
    out.append(("deixis/demo/plain", "", b"no encoding"))
    return out


def _write(path: Path, samples: list[tuple[str, str, bytes]], repeat: int = 1) -> None:
    with McapLogWriter(path, "zstd") as writer:
        for i in range(repeat):
            for j, (key, enc, payload) in enumerate(samples):
                writer.write(key, enc, payload, T0 + (i * len(samples) + j) * 1_000_000)


def test_round_trip_keeps_keys_encodings_bytes_times_and_order(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    samples = _samples()
    _write(path, samples, repeat=3)
    back = list(read_samples(path))
    assert [(s.key, s.encoding, s.payload) for s in back] == samples * 3
    assert [s.log_time_ns for s in back] == [T0 + i * 1_000_000 for i in range(3 * len(samples))]
    say = next(s for s in back if s.key.endswith("/Say"))
    stamp = stamp_of(say.payload, say.encoding)
    assert stamp is not None and say.publish_time_ns == round(stamp * 1e9)
    plain = next(s for s in back if s.key.endswith("/plain"))
    assert plain.publish_time_ns == plain.log_time_ns  # no stamp: the log time


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_the_file_is_mcap_with_json_schemas_and_the_zenoh_encoding(
    tmp_path: Path, compression: str
) -> None:
    path = tmp_path / "a.mcap"
    with McapLogWriter(path, compression) as writer:  # type: ignore[arg-type]
        for j, (key, enc, payload) in enumerate(_samples()):
            writer.write(key, enc, payload, T0 + j)
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        frame = channels["deixis/demo/ex/Frame"]
        assert frame.message_encoding == MSGPACK_ENCODING
        assert frame.metadata[ZENOH_ENCODING] == "application/msgpack;deixis.Frame/1"
        schema = summary.schemas[frame.schema_id]
        assert schema.name == "deixis.Frame" and schema.encoding == "jsonschema"
        assert json.loads(schema.data)["x-deixis-encoding"] == frame.metadata[ZENOH_ENCODING]
        jpeg = channels["deixis/demo/pointer/cam0/projection"]
        assert (jpeg.schema_id, jpeg.message_encoding) == (0, "image/jpeg")
        assert summary.statistics is not None
        assert summary.statistics.message_count == len(_samples())
        chunks = summary.chunk_indexes
        assert chunks and {c.compression for c in chunks} == {
            "" if compression == "none" else compression
        }
        assert sum(1 for _ in reader.iter_messages()) == len(_samples())


def test_channel_spec_names_only_known_deixis_messages() -> None:
    assert channel_spec("k", "application/msgpack;deixis.Say/1").schema_name == "Say"
    unknown = channel_spec("k", "application/msgpack;deixis.Nope/1")
    assert (unknown.schema_name, unknown.message_encoding) == (None, MSGPACK_ENCODING)
    assert channel_spec("k", "").message_encoding == "zenoh/bytes"


def _big(path: Path) -> int:
    """40 samples of 300 kB (several chunks); returns the file size."""
    with McapLogWriter(path) as writer:
        for i in range(40):
            writer.write("deixis/demo/big", "zenoh/bytes", os.urandom(300_000), T0 + i)
    return path.stat().st_size


def _read_until_error(path: Path) -> tuple[int, RecordingError]:
    count = 0
    with pytest.raises(RecordingError) as caught:
        for _ in read_samples(path):
            count += 1
    return count, caught.value


def test_a_truncated_file_yields_every_whole_chunk_then_names_the_offset(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    size = _big(full)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[: size // 2])
    count, err = _read_until_error(cut)
    assert 0 < count < 40
    assert err.path == cut and 0 < err.offset < size // 2
    assert "truncated" in str(err) and str(cut) in str(err) and f"byte {err.offset}" in str(err)


def test_a_flipped_byte_is_a_corrupt_chunk_at_its_offset(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    size = _big(full)
    data = bytearray(full.read_bytes())
    data[size // 2] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    count, err = _read_until_error(bad)
    assert 0 < count < 40 and err.offset <= size // 2
    assert "corrupt chunk" in err.reason and "crc" in err.reason.lower()


def test_not_mcap_and_empty_files_are_named(tmp_path: Path) -> None:
    for name, content in (("text.mcap", b"hello, this is not mcap at all"), ("empty.mcap", b"")):
        path = tmp_path / name
        path.write_bytes(content)
        count, err = _read_until_error(path)
        assert count == 0 and err.offset == 0 and "not an MCAP file" in err.reason
    count, err = _read_until_error(tmp_path / "missing.mcap")
    assert count == 0 and "cannot open" in err.reason


def test_a_file_without_its_end_is_truncated_at_the_end(tmp_path: Path) -> None:
    """A recorder killed between chunks: every message is there, then the missing data end."""
    path = tmp_path / "a.mcap"
    writer = McapLogWriter(path)
    for i in range(40):
        writer.write("deixis/demo/big", "zenoh/bytes", os.urandom(300_000), T0 + i)
    whole = path.read_bytes()  # what a killed process leaves on disk: its chunks so far
    writer.close()
    cut = tmp_path / "killed.mcap"
    cut.write_bytes(whole)
    count, err = _read_until_error(cut)
    assert count > 0 and err.offset == len(whole)
    assert "ends before its data-end record" in err.reason
