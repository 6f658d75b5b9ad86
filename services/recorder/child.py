"""`deixis record` as a child process, for `deixis up --record` and `deixis bench record`.

A recorder in its own process has its own GIL and writer thread: recording 30 fps of RGB-D
cannot slow the hub or the caller. It says `READY_TEXT` on stderr once it is subscribed, and
prints its JSON summary on stdout when SIGINT (or `--seconds`) stops it.
"""

from __future__ import annotations

import sys

#: The stderr line the recorder starts with once its subscriptions are declared.
READY_TEXT = "deixis record: recording"


def record_command(
    path: str,
    cell: str | None,
    overrides: list[str],
    log_level: str | None,
    extra: list[str] | None = None,
) -> list[str]:
    """The command line of a `deixis record PATH --json --quiet` child of this cell."""
    cmd = [sys.executable, "-m", "cli.main", "record", path, "--json", "--quiet", *(extra or [])]
    if cell:
        cmd += ["--cell", cell]
    for item in overrides:
        cmd += ["--set", item]
    if log_level:
        cmd += ["--log-level", log_level]
    return cmd
