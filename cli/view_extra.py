"""The view and recording commands' first check: the `view` extra is installed, else one line.

`deixis view`, `record`, `replay` and `export` need foxglove-sdk, mcap and rosbags, which a robot
PC running only the pipeline does not; without them these commands refuse in one line (exit 2).
"""

from __future__ import annotations

import importlib.util
import sys

#: The import names of the `[view]` extra in pyproject.toml (a test keeps the two equal).
VIEW_PACKAGES = ("foxglove", "mcap", "rosbags", "zstandard", "lz4")
#: pip names where they differ from the import names.
PIP_NAMES = {"foxglove": "foxglove-sdk"}
HINT = "pip install 'deixis[view]'"


def missing_view(command: str) -> bool:
    """True (after saying so on stderr) when a package of the view extra cannot be imported."""
    missing = [name for name in VIEW_PACKAGES if importlib.util.find_spec(name) is None]
    if missing:
        names = ", ".join(PIP_NAMES.get(name, name) for name in missing)
        print(
            f"deixis: {command} needs the view extra ({names} not installed): {HINT}",
            file=sys.stderr,
        )
    return bool(missing)
