"""Where a command writes a file nobody named: beside the user's cell file, else a state directory.

Never the current directory (often a source checkout) and never the package (the built-in demo
cell lives in it). Beside a cell file `CELL.toml` the file is `CELL.NAME` (cells that share a
directory keep theirs apart); in the state directory it is `CELL/NAME`, by the cell's name. The
state directory is `$DEIXIS_STATE_DIR`, else systemd's `$STATE_DIRECTORY`
(`StateDirectory=deixis`: /var/lib/deixis), else `$XDG_STATE_HOME/deixis`, else
`~/.local/state/deixis`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from settings.load import DEFAULT_CELL_FILE, cell_path


def state_dir(environ: Mapping[str, str] | None = None) -> Path:
    """deixis's own state directory (not created here)."""
    env = os.environ if environ is None else environ
    if env.get("DEIXIS_STATE_DIR"):
        return Path(env["DEIXIS_STATE_DIR"])
    if env.get("STATE_DIRECTORY"):  # systemd: StateDirectory=, maybe several paths
        return Path(env["STATE_DIRECTORY"].split(":")[0])
    if env.get("XDG_STATE_HOME"):
        return Path(env["XDG_STATE_HOME"]) / "deixis"
    return Path.home() / ".local" / "state" / "deixis"


def _is_users(cell_file: Path) -> bool:
    """A cell file outside the installed package, in a directory this user may write to."""
    resolved = cell_file.resolve()
    inside_package = resolved == DEFAULT_CELL_FILE or resolved.is_relative_to(
        DEFAULT_CELL_FILE.parent
    )
    return not inside_package and os.access(resolved.parent, os.W_OK)


def default_file(
    name: str, cell_file: str | Path | None, cell: str, environ: Mapping[str, str] | None = None
) -> Path:
    """Where a command writes `name` (e.g. workspace.json) by default for the cell named `cell`,
    whose file is `cell_file` (None: `$DEIXIS_CELL`, else the demo cell)."""
    path = cell_path(cell_file, environ)
    if path.is_file() and _is_users(path):
        return path.resolve().with_name(f"{path.stem}.{name}")
    safe = cell if cell not in ("", ".", "..") else "cell"
    return state_dir(environ) / safe / name
