"""`deixis calibrate aruco|web|robot`: the workspace from the board's markers, or from clicked
corners; the robot's frame from point pairs.

The ArUco calibrator is product code; the click-the-corners page is lab code (it needs the
`lab` extra's aiohttp), imported only when asked for.
"""

from __future__ import annotations

import argparse

from cli.args import add_settings_args, count, port, positive
from cli.lab_extra import missing_lab
from settings import Settings

SETTINGS_ON_SUBCOMMANDS = True


def register(p: argparse.ArgumentParser) -> None:
    cal = p.add_subparsers(dest="calibrate", required=True, metavar="HOW")
    c = cal.add_parser("aruco", help="from the board's ArUco markers 100-103")
    add_settings_args(c)
    c.add_argument("--samples", type=count, default=None, help="poses per marker (default 20)")
    c.add_argument(
        "--timeout", type=positive, default=None, help="seconds to see all markers (default 30)"
    )
    c.add_argument("--json", action="store_true", help="print the result as the last line")
    c.add_argument("--out", default=None, help="workspace file (default workspace.file)")
    c.add_argument("--csv", default=None, help="reference CSV (default: the file's .csv)")
    c = cal.add_parser("web", help="serve a page to click the table's corners")
    add_settings_args(c)
    c.add_argument("--port", type=port, default=None, help="default 8090; 0 = any free port")
    c.add_argument("--host", default=None, help="default 127.0.0.1")
    c.add_argument("--out", default=None, help="workspace file (default workspace.file)")
    c = cal.add_parser("robot", help="the robot base's pose in the workplane, from point pairs")
    add_settings_args(c)
    c.add_argument(
        "--pair",
        action="append",
        default=[],
        metavar="WX,WY,WZ=RX,RY,RZ",
        help="a point in the workplane = the same point in the robot base frame, metres "
        "(repeat, 3 or more)",
    )
    c.add_argument("--csv", default=None, metavar="FILE", help="pairs, one per line (see README)")
    c.add_argument(
        "--source",
        choices=("tcp", "sim"),
        default=None,
        help="tcp: record deixis/{cell}/robot/tcp while the tool tip touches each of "
        "calibrate.robot.markers; sim: the simulated robot touches them",
    )
    c.add_argument("--json", action="store_true", help="print the result as the last line")
    c.add_argument("--out", default=None, help="robot frame file (default robot.file)")


def run(settings: Settings, args: argparse.Namespace) -> int:
    if args.calibrate == "aruco":
        from services.calibrate.aruco_cmd import run_calibrate_aruco

        return run_calibrate_aruco(settings, args)
    if args.calibrate == "robot":
        from services.calibrate.robot_cmd import run_calibrate_robot

        return run_calibrate_robot(settings, args)
    if missing_lab("deixis calibrate web"):
        return 2
    from lab.calibrate_web.server import run_calibrate_web

    return run_calibrate_web(settings, args)
