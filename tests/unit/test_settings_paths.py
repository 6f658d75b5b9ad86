"""Where a command writes a file nobody named: beside the user's cell file, else the state
directory; never the current directory, never the package."""

from __future__ import annotations

import shutil
from pathlib import Path

from services.calibrate.publish import load_hint, workspace_path
from settings import load_settings
from settings.load import DEFAULT_CELL_FILE
from settings.paths import default_file, state_dir


def test_the_state_directory_follows_deixis_then_systemd_then_xdg_then_home() -> None:
    home = Path.home() / ".local" / "state" / "deixis"
    assert state_dir({}) == home
    assert state_dir({"XDG_STATE_HOME": "/x"}) == Path("/x/deixis")
    assert state_dir({"XDG_STATE_HOME": "/x", "STATE_DIRECTORY": "/var/lib/deixis"}) == Path(
        "/var/lib/deixis"
    )
    env = {"DEIXIS_STATE_DIR": "/s", "STATE_DIRECTORY": "/var/lib/deixis:/other"}
    assert state_dir(env) == Path("/s")
    assert state_dir({"STATE_DIRECTORY": "/var/lib/deixis:/other"}) == Path("/var/lib/deixis")


def test_the_demo_cell_writes_to_the_state_directory_not_the_package(tmp_path: Path) -> None:
    env = {"DEIXIS_STATE_DIR": str(tmp_path)}
    assert default_file("workspace.json", None, "demo", env) == tmp_path / "demo/workspace.json"
    explicit = default_file("workspace.json", str(DEFAULT_CELL_FILE), "demo", env)
    assert explicit == tmp_path / "demo/workspace.json"
    # A cell name that is a path step of its own stays inside the state directory.
    assert default_file("workspace.json", None, "..", env) == tmp_path / "cell/workspace.json"


def test_a_users_cell_file_gets_its_own_file_beside_it(tmp_path: Path) -> None:
    cell = tmp_path / "cells" / "line2.toml"
    cell.parent.mkdir()
    shutil.copy(DEFAULT_CELL_FILE, cell)
    env = {"DEIXIS_STATE_DIR": str(tmp_path / "state")}
    assert (
        default_file("workspace.json", cell, "demo", env) == tmp_path / "cells/line2.workspace.json"
    )
    # $DEIXIS_CELL counts as the user's choice too.
    env["DEIXIS_CELL"] = str(cell)
    assert (
        default_file("workspace.json", None, "demo", env) == tmp_path / "cells/line2.workspace.json"
    )


def test_the_calibrators_take_out_then_workspace_file_then_the_default(tmp_path: Path) -> None:
    settings = load_settings(None, [], environ={})
    chosen = workspace_path(settings, None, str(DEFAULT_CELL_FILE))
    assert chosen.name == "workspace.json" and chosen.parent.name == "demo"
    assert not chosen.is_relative_to(DEFAULT_CELL_FILE.parents[2])  # not the checkout
    assert workspace_path(settings, str(tmp_path / "a.json"), None) == tmp_path / "a.json"
    named = load_settings(None, [f"workspace.file={tmp_path / 'w.json'}"], environ={})
    assert workspace_path(named, None, None) == tmp_path / "w.json"
    assert load_hint(named, tmp_path / "w.json") is None
    hint = load_hint(settings, chosen)
    assert hint is not None and f'workspace.file = "{chosen}"' in hint
