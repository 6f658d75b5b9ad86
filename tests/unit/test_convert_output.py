"""The converters write the bundled model only when its hash is the recorded one."""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

from lab.convert.movenet import clean_workdir, converter_parser, open_workdir, write_if_expected


def _args(tmp_path: Path, *extra: str) -> argparse.Namespace:
    parser = converter_parser("test", tmp_path / "bundled.onnx", "0" * 64, "photo")
    return parser.parse_args(["--output", str(tmp_path / "out" / "model.onnx"), *extra])


def test_an_unexpected_hash_writes_nothing_unless_accepted(tmp_path: Path) -> None:
    model = tmp_path / "built.onnx"
    model.write_bytes(b"not the recorded model")
    args = _args(tmp_path)
    assert write_if_expected(args, model, "0" * 64) is None
    assert not (tmp_path / "out" / "model.onnx").exists()
    accepted = _args(tmp_path, "--accept-new-hash")
    digest = write_if_expected(accepted, model, "0" * 64)
    assert digest == hashlib.sha256(b"not the recorded model").hexdigest()
    assert (tmp_path / "out" / "model.onnx").read_bytes() == b"not the recorded model"


def test_the_recorded_hash_is_written_and_a_temporary_workdir_is_removed(tmp_path: Path) -> None:
    model = tmp_path / "built.onnx"
    model.write_bytes(b"model")
    args = _args(tmp_path)
    assert write_if_expected(args, model, hashlib.sha256(b"model").hexdigest()) is not None
    workdir, temporary = open_workdir(args, "convert-test-")
    assert temporary and workdir.is_dir()
    clean_workdir(args, workdir, temporary)
    assert not workdir.exists()
