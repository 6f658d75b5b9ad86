"""`deixis board`: the printable calibration board at true size."""

from __future__ import annotations

import argparse

from settings import Settings


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("--kind", choices=["target", "grid"], default="target")
    p.add_argument("--out", required=True, metavar="FILE.pdf|FILE.png")
    p.add_argument("--dpi", type=float, default=None, help="PNG resolution (default 150)")
    p.add_argument("--tile", choices=["a4", "a3"], default=None, help="PDF on A4/A3 pages")


def run(settings: Settings, args: argparse.Namespace) -> int:
    from services.calibrate.board_cmd import run_board

    return run_board(settings, args)
