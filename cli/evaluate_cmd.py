"""`deixis evaluate accuracy|pick|place|pose`: the reference's protocols, and a pose backend
against the simulation's truth (lab code, the `lab` extra)."""

from __future__ import annotations

import argparse

from cli.args import add_settings_args, count, positive
from cli.lab_extra import missing_lab
from settings import Settings

SETTINGS_ON_SUBCOMMANDS = True


def _decision_arg(e: argparse.ArgumentParser) -> None:
    e.add_argument(
        "--decision",
        choices=["posterior", "window"],
        default=None,
        help="how deixis's snap decides (snap.decision; default the cell's); the reference's "
        "always uses the window rule",
    )


def _scenario_args(e: argparse.ArgumentParser) -> None:
    e.add_argument(
        "--scenarios",
        type=int,
        default=None,
        metavar="N",
        help="sim: run the protocol on N drawn operators and cameras (the robustness sweep)",
    )
    e.add_argument(
        "--scenario-seed",
        type=int,
        default=None,
        metavar="S",
        help="which scenarios --scenarios draws (default the reporting seed; tune on others)",
    )


def register(p: argparse.ArgumentParser) -> None:
    ev = p.add_subparsers(dest="evaluate", required=True, metavar="PROTOCOL")
    e = ev.add_parser("accuracy", help="10 board targets, N localized gestures per target and hand")
    add_settings_args(e)
    e.add_argument("--source", choices=["sim", "live"], default="sim", help="default sim")
    e.add_argument("--samples", type=int, default=100, help="gestured points per target and hand")
    e.add_argument("--targets", default=None, help="comma-separated board targets (default all)")
    e.add_argument(
        "--hands", default="dominant,non_dominant", help="dominant, non_dominant or both (default)"
    )
    e.add_argument(
        "--dominant",
        choices=["right", "left"],
        default=None,
        help="live: the operator's dominant hand (default right); sim: sim.operator.handedness",
    )
    e.add_argument(
        "--timeout",
        type=float,
        default=60.0,
        help="live: seconds to wait for each gesture and for the markers (default 60)",
    )
    e.add_argument(
        "--hold",
        type=float,
        default=None,
        help="sim: seconds each gesture holds (default: N points at the pipeline's expected rate)",
    )
    e.add_argument("--json", action="store_true", help="print the summary JSON as the last line")
    e.add_argument("--out", default=None, help="write results.json, results.md and PNG plots here")
    e.add_argument(
        "--fit-correction",
        default=None,
        metavar="FILE",
        help="write the per-hand table correction fitted on this run (pointer.correction_file)",
    )
    e.add_argument(
        "--online-correction",
        action="store_true",
        help="sim: confirm each target's deixis window with its truth, the pointer learning "
        "online (pointer.online_correction); reports the error before/after the 20th",
    )
    e.add_argument(
        "--rounds",
        type=int,
        default=None,
        help="sim: passes over the targets per hand (default 1; 3 with --online-correction)",
    )
    _scenario_args(e)
    e = ev.add_parser("pick", help="four bolts in a square of side l; success rate per l")
    add_settings_args(e)
    e.add_argument("--sides", default="40,30,20,10,8,6,4,2", help="square sides l in cm")
    e.add_argument("--selections", type=int, default=10, help="selections per bolt")
    _decision_arg(e)
    e.add_argument(
        "--wait-ambiguous",
        action="store_true",
        help="goals wait out ambiguous gestures (deixis's default) instead of taking the nearest",
    )
    e.add_argument(
        "--hold", type=float, default=None, help="seconds each gesture holds (default from fps)"
    )
    e.add_argument("--json", action="store_true", help="print the summary JSON as the last line")
    e.add_argument("--out", default=None, help="write results.json, results.md and PNG plots here")
    _scenario_args(e)
    e = ev.add_parser("place", help="square areas of side 20, 10, 5 cm; success rate and offset")
    add_settings_args(e)
    e.add_argument("--sizes", default="20,10,5", help="area sides in cm")
    e.add_argument("--places", type=int, default=5, help="places on the table per size (1-5)")
    _decision_arg(e)
    e.add_argument("--selections", type=int, default=10, help="selections per area")
    e.add_argument(
        "--hold", type=float, default=None, help="seconds each gesture holds (default from fps)"
    )
    e.add_argument("--json", action="store_true", help="print the summary JSON as the last line")
    e.add_argument("--out", default=None, help="write results.json, results.md and PNG plots here")
    _scenario_args(e)
    e = ev.add_parser(
        "pose", help="a pose backend against the simulation's keypoints, per keypoint and phase"
    )
    add_settings_args(e)
    e.add_argument("--backend", default=None, help="pose backend (default the cell's pose.backend)")
    e.add_argument(
        "--seconds",
        type=positive,
        default=None,
        help="simulated seconds of the scripted session (default 60)",
    )
    e.add_argument("--every", type=count, default=2, help="score every Nth frame (default 2)")
    e.add_argument("--json", action="store_true", help="print the summary JSON as the last line")
    e.add_argument("--out", default=None, help="write results.json, results.md and PNG plots here")


def run(settings: Settings, args: argparse.Namespace) -> int:
    if missing_lab("deixis evaluate"):
        return 2
    from lab.evaluate.command import run_evaluate

    return run_evaluate(settings, args)
