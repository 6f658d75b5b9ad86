"""`deixis board`: the printable calibration board as a PDF (true size, or tiled) or a PNG.

The board is `workspace.board` (80 x 60 cm between the centres of markers 100-103 by default,
on 94 x 74 cm paper): the same description the ArUco calibrator looks for and, by default,
the one the simulated cell renders.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from services.calibrate.board_layout import board_drawing
from services.calibrate.board_pdf import write_pdf
from services.calibrate.board_png import write_png
from settings import Settings

DEFAULT_DPI = 150.0


def run_board(settings: Settings, args: argparse.Namespace) -> int:
    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in (".pdf", ".png"):
        print(f"deixis board: --out must end in .pdf or .png, got {out.name!r}", file=sys.stderr)
        return 2
    if suffix == ".png" and args.tile:
        print("deixis board: --tile is for PDF output", file=sys.stderr)
        return 2
    board = settings.workspace.board
    try:
        drawing = board_drawing(board, args.kind)
    except AttributeError:
        print(f"deixis board: unknown ArUco dictionary {board.dictionary!r}", file=sys.stderr)
        return 2
    size = f"{drawing.width_m * 100:g} x {drawing.height_m * 100:g} cm"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        if suffix == ".pdf":
            write_pdf(out, drawing, args.tile)
            how = f"tiled on {args.tile.upper()} sheets" if args.tile else "one page at true size"
            print(f"deixis board: wrote {out} ({args.kind}, {size}, {how})")
        else:
            dpi = float(args.dpi) if args.dpi is not None else DEFAULT_DPI
            try:
                write_png(out, drawing, dpi)
            except ValueError as exc:
                print(f"deixis board: {exc}", file=sys.stderr)
                return 2
            print(f"deixis board: wrote {out} ({args.kind}, {size} at {dpi:g} dpi)")
    except OSError as exc:
        print(f"deixis board: cannot write {out}: {exc}", file=sys.stderr)
        return 1
    return 0
