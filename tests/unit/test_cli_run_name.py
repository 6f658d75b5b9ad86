"""`deixis run --name`: an instance name that cannot be a key chunk stops before anything starts."""

from __future__ import annotations

import pytest

from cli.main import main


def test_run_refuses_an_instance_name_that_is_not_a_key_chunk(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["run", "snap", "--name", "snap/reference"]) == 2
    err = capsys.readouterr().err
    assert "--name" in err and "letters, digits" in err
