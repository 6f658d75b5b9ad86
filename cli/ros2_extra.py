"""`deixis run ros2`'s first check: the `ros2` extra is installed, else one line saying how.

The ROS 2 node needs rosbags (type hashes and CDR without ROS) and xxhash (rmw_zenoh's GIDs); a robot PC running only the
pipeline does not, so without it `deixis run ros2` refuses in one line (exit 2).
"""

from __future__ import annotations

import importlib.util
import sys

#: The import names of the `[ros2]` extra in pyproject.toml (a test keeps the two equal).
ROS2_PACKAGES = ("rosbags", "xxhash")
HINT = "pip install 'deixis[ros2]'"


def missing_ros2(command: str) -> bool:
    """True (after saying so on stderr) when a package of the ros2 extra cannot be imported."""
    missing = [name for name in ROS2_PACKAGES if importlib.util.find_spec(name) is None]
    if missing:
        print(
            f"deixis: {command} needs the ros2 extra ({', '.join(missing)} not installed): {HINT}",
            file=sys.stderr,
        )
    return bool(missing)
