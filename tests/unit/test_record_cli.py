"""record, replay and export refuse bad input in one line with exit 2, before any Zenoh."""

from __future__ import annotations

from pathlib import Path

import pytest

from cli.main import main
from services.mcaplog.writer import McapLogWriter


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    path = tmp_path / "ok.mcap"
    with McapLogWriter(path) as writer:
        writer.write("deixis/demo/x", "zenoh/bytes", b"x", 1)
    return path


def _fails(argv: list[str], capsys: pytest.CaptureFixture[str], *words: str) -> None:
    code = _main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 or "usage:" in err, err
    for word in words:
        assert word in err, err


def _main(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's refusal of an option's value
        return int(exc.code or 0)


def test_replay_refuses_a_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _fails(["replay", str(tmp_path / "none.mcap")], capsys, "no such file", "none.mcap")


def test_replay_and_export_refuse_a_file_that_is_not_mcap(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording")
    _fails(["replay", str(text)], capsys, "is not an MCAP file")
    _fails(["export", str(text), "--rosbag2", str(tmp_path / "bag")], capsys, "not an MCAP")


@pytest.mark.parametrize("speed", ["fast", "0", "-1", "inf"])
def test_replay_refuses_a_bad_speed(
    recording: Path, speed: str, capsys: pytest.CaptureFixture[str]
) -> None:
    _fails(["replay", str(recording), "--speed", speed], capsys, "--speed")


def test_replay_and_record_refuse_a_bad_key_expression(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _fails(["replay", str(recording), "--keys", "deixis//x"], capsys, "not a Zenoh key expression")
    _fails(
        ["record", str(tmp_path / "new.mcap"), "deixis/demo/**/**/#"],
        capsys,
        "not a Zenoh key expression",
    )
    assert not (tmp_path / "new.mcap").exists()


def test_record_refuses_a_missing_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _fails(["record", str(tmp_path / "no" / "x.mcap")], capsys, "does not exist")
    _fails(["up", "--record", str(tmp_path / "no" / "x.mcap")], capsys, "--record")


def test_export_refuses_an_existing_output(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _fails(["export", str(recording), "--rosbag2", str(tmp_path)], capsys, "already exists")


@pytest.mark.parametrize(
    "argv",
    [
        ["record", "x.mcap"],
        ["replay", "x.mcap"],
        ["export", "x.mcap", "--rosbag2", "out"],
        ["up", "--record", "x.mcap"],
        ["bench", "record"],
    ],
    ids=lambda a: " ".join(a[:2]),
)
def test_without_the_view_extra_each_says_how_to_install_it(
    argv: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        "cli.view_extra.importlib.util.find_spec",
        lambda name, *a: None if name == "mcap" else real(name, *a),
    )
    assert _main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'deixis[view]'" in err and "mcap" in err
