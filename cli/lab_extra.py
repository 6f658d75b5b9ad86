"""The lab commands' first check: the `lab` extra is installed, else one line saying how.

`pip install .` on a robot PC brings only what the services need; evaluate, bench and the web
calibrator then refuse in one line (exit 2) instead of failing on an import deep inside.
"""

from __future__ import annotations

import importlib.util
import sys

#: The import names of the `[lab]` extra in pyproject.toml (a test keeps the two equal).
LAB_PACKAGES = ("aiohttp", "matplotlib", "psutil", "websockets")
HINT = "pip install 'deixis[lab]'"


def missing_lab(command: str) -> bool:
    """True (after saying so on stderr) when a package of the lab extra cannot be imported."""
    missing = [name for name in LAB_PACKAGES if importlib.util.find_spec(name) is None]
    if missing:
        print(
            f"deixis: {command} is lab code and needs the lab extra "
            f"({', '.join(missing)} not installed): {HINT}",
            file=sys.stderr,
        )
    return bool(missing)
