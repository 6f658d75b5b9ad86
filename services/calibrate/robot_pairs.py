"""Point pairs for the robot's frame, as people give them: typed on the command line, in a CSV,
or named board markers whose workplane position the board layout knows.

Every pair is one point in the workplane and the same point in the robot base frame, metres.
Bad input raises :class:`PairError` naming the argument or the file and line, and what to fix.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from settings.board import BoardConfig

F64 = NDArray[np.float64]
Xyz = tuple[float, float, float]
Pair = tuple[Xyz, Xyz]

#: The CSV's header (metres; `label` may be empty): one pair per line after it.
CSV_HEADER = ("label", "workplane_x", "workplane_y", "workplane_z", "robot_x", "robot_y", "robot_z")
PAIR_FORMAT = '"wx,wy,wz=rx,ry,rz" (workplane = robot base, metres)'


class PairError(ValueError):
    """Point pairs that cannot be read; the message says where and what to fix."""


@dataclass(frozen=True)
class Pairs:
    """Labels and the matching points, (N, 3) each, workplane and robot base frame."""

    labels: list[str]
    workplane: F64
    robot: F64

    def __len__(self) -> int:
        return len(self.labels)


def _xyz(text: str, where: str) -> Xyz:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise PairError(f"{where}: {text!r} needs three numbers x,y,z, got {len(parts)}")
    try:
        values = [float(p) for p in parts]
    except ValueError as exc:
        raise PairError(f"{where}: {text!r} is not three numbers x,y,z ({exc})") from exc
    if not all(math.isfinite(v) for v in values):
        raise PairError(f"{where}: {text!r} has a number that is not finite")
    return values[0], values[1], values[2]


def parse_pair(text: str, where: str = "--pair") -> Pair:
    """One typed pair ``"wx,wy,wz=rx,ry,rz"``."""
    workplane, sep, robot = text.partition("=")
    if not sep:
        raise PairError(f"{where} {text!r}: expected {PAIR_FORMAT}")
    return _xyz(workplane, f"{where} {text!r} (workplane)"), _xyz(
        robot, f"{where} {text!r} (robot)"
    )


def typed_pairs(texts: list[str]) -> Pairs:
    rows = [parse_pair(t) for t in texts]
    labels = [f"pair {i + 1}" for i in range(len(rows))]
    return _pairs(labels, rows)


def csv_pairs(path: str | Path) -> Pairs:
    """The pairs of a CSV with `CSV_HEADER`; blank lines and lines starting with # are skipped."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise PairError(f"{p} cannot be read: {exc}") from exc
    return parse_csv(text, str(p))


def parse_csv(text: str, name: str = "CSV") -> Pairs:
    lines = [
        (n, line)
        for n, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise PairError(f"{name} is empty: expected the header {','.join(CSV_HEADER)}")
    n0, head = lines[0]
    header = tuple(c.strip() for c in next(csv.reader([head])))
    if header != CSV_HEADER:
        raise PairError(
            f"{name} line {n0}: the header must be {','.join(CSV_HEADER)} (metres), "
            f"got {','.join(header)}"
        )
    labels: list[str] = []
    rows = []
    seen: dict[str, int] = {}
    for n, line in lines[1:]:
        cells = [c.strip() for c in next(csv.reader(io.StringIO(line)))]
        where = f"{name} line {n}"
        if len(cells) != len(CSV_HEADER):
            raise PairError(f"{where}: expected {len(CSV_HEADER)} columns, got {len(cells)}")
        label = cells[0] or f"line {n}"
        if label in seen:
            raise PairError(f"{where}: label {label!r} is already used on line {seen[label]}")
        seen[label] = n
        rows.append(
            (
                _xyz(",".join(cells[1:4]), f"{where} ({label}, workplane)"),
                _xyz(",".join(cells[4:7]), f"{where} ({label}, robot)"),
            )
        )
        labels.append(label)
    return _pairs(labels, rows)


def _pairs(labels: list[str], rows: list[Pair]) -> Pairs:
    if len(rows) < 3:
        raise PairError(f"the robot's frame needs at least 3 point pairs, got {len(rows)}")
    wp = np.array([r[0] for r in rows], dtype=np.float64)
    rb = np.array([r[1] for r in rows], dtype=np.float64)
    return Pairs(labels, wp, rb)


def marker_positions(board: BoardConfig) -> dict[str, F64]:
    """Every point of the board a tool tip can touch: corner markers by id, targets by name,
    at their printed centres in the workplane (z = 0, the board's surface)."""
    w, h = board.width_m, board.height_m
    corners = [(0.0, 0.0), (0.0, h), (w, h), (w, 0.0)]
    out = {
        str(mid): np.array([x, y, 0.0])
        for mid, (x, y) in zip(board.marker_ids, corners, strict=True)
    }
    out.update({name: np.array([x, y, 0.0]) for name, (x, y) in board.targets.items()})
    return out


def touch_points(board: BoardConfig, names: list[str]) -> dict[str, F64]:
    """The named board points, in order; an unknown or repeated name is refused."""
    known = marker_positions(board)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise PairError(
            f"calibrate.robot.markers names {unknown}, which workspace.board does not have: "
            f"use corner marker ids {[str(m) for m in board.marker_ids]} or targets "
            f"{list(board.targets)}"
        )
    if len(set(names)) != len(names):
        raise PairError(f"calibrate.robot.markers names a marker twice: {names}")
    if len(names) < 3:
        raise PairError(f"calibrate.robot.markers needs at least 3 markers, got {names}")
    return {n: known[n] for n in names}
