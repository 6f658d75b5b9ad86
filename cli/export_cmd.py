"""`deixis export FILE.mcap --rosbag2 OUT/`: pointed points and images as a ROS 2 bag.

Exit 0, 1 when the recording turns out damaged part-way (the bag holds what came before it),
2 for bad arguments (no such recording, not MCAP, OUT already exists).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cli.replay_cmd import bad_file
from cli.view_extra import missing_view
from schemas.jsonview import dumps
from settings import Settings


def run(settings: Settings, args: argparse.Namespace) -> int:
    if missing_view("deixis export"):
        return 2
    path, out = Path(args.file), Path(args.rosbag2)
    wrong = bad_file(path)
    if wrong is None and out.exists():
        wrong = f"{out} already exists: rosbag2 writes a new directory; remove it or choose another"
    if wrong is None and not out.parent.is_dir():
        wrong = f"directory {out.parent} does not exist"
    if wrong is not None:
        print(f"deixis export: {wrong}", file=sys.stderr)
        return 2
    from services.recorder.export import export_rosbag2

    report = export_rosbag2(path, out)
    total = sum(report.messages.values())
    print(
        f"deixis export: {total} ROS messages on {len(report.messages)} topics in {out}"
        + (
            "; skipped " + ", ".join(f"{n} {why}" for why, n in sorted(report.skipped.items()))
            if report.skipped
            else ""
        ),
        file=sys.stderr,
    )
    if args.json:
        print(
            dumps(
                {
                    "bag": str(out),
                    "topics": dict(sorted(report.messages.items())),
                    "skipped": dict(sorted(report.skipped.items())),
                    "error": None if report.error is None else str(report.error),
                }
            )
        )
    if report.error is not None:
        print(f"deixis export: stopped: {report.error}", file=sys.stderr)
        return 1
    return 0


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE.mcap", help="a recording of `deixis record`")
    p.add_argument(
        "--rosbag2",
        required=True,
        metavar="OUT",
        help="the bag directory to create (rosbag2, MCAP storage)",
    )
    p.add_argument("--json", action="store_true", help="print the topics and counts as JSON")
