"""What the printed board carries and where, in metres on the paper; drawn by board_png/board_pdf.

The paper's origin is its lower-left corner, y up. The workplane origin (marker 100's centre)
sits ``margin_m`` in from the lower-left, so marker centres are ``width_m`` x ``height_m``
apart (80 x 60 cm by default) and the paper is 2 x margin larger (94 x 74 cm by default).
This is the same board the simulated cell renders: both read a `BoardConfig`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from settings.board import BoardConfig

Rgb = tuple[float, float, float]
Kind = Literal["target", "grid"]

BLACK: Rgb = (0.0, 0.0, 0.0)
INK: Rgb = (0.1, 0.1, 0.12)
RED: Rgb = (0.8, 0.12, 0.12)
GREY: Rgb = (0.6, 0.6, 0.6)
WHITE: Rgb = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class Rect:
    x: float
    y: float
    w: float
    h: float
    rgb: Rgb = BLACK


@dataclass(frozen=True)
class Line:
    x0: float
    y0: float
    x1: float
    y1: float
    width: float
    rgb: Rgb = INK


@dataclass(frozen=True)
class Circle:
    """Filled when ``width`` is 0, else a ring of that stroke width."""

    cx: float
    cy: float
    r: float
    width: float = 0.0
    rgb: Rgb = INK


@dataclass(frozen=True)
class Text:
    """``height`` is the capital height; ``x`` is the left end or the centre (``centred``)."""

    x: float
    y: float
    height: float
    text: str
    centred: bool = False
    rgb: Rgb = INK


Item = Rect | Line | Circle | Text
#: Workplane (x, y) -> paper (x, y).
Place = Callable[[float, float], tuple[float, float]]


@dataclass
class BoardDrawing:
    """The paper size and everything on it, in drawing order."""

    width_m: float
    height_m: float
    origin: tuple[float, float]
    items: list[Item] = field(default_factory=list)
    title: str = ""


def marker_cells(dictionary: str, marker_id: int) -> NDArray[np.bool_]:
    """The marker as a boolean grid (True = black), its border included, row 0 at the top."""
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    cells = int(d.markerSize) + 2
    img = cv2.aruco.generateImageMarker(d, marker_id, cells, borderBits=1)
    return np.asarray(img < 128)


def _marker_items(cx: float, cy: float, size: float, cells: NDArray[np.bool_]) -> list[Item]:
    """Black runs of each row as rectangles; the printed marker's top is toward +y."""
    n = cells.shape[0]
    step = size / n
    x0, top = cx - size / 2, cy + size / 2
    out: list[Item] = []
    for r in range(n):
        c = 0
        while c < n:
            if not cells[r, c]:
                c += 1
                continue
            start = c
            while c < n and cells[r, c]:
                c += 1
            out.append(Rect(x0 + start * step, top - (r + 1) * step, (c - start) * step, step))
    return out


def board_drawing(board: BoardConfig, kind: Kind = "target") -> BoardDrawing:
    """The reference 80 x 60 cm board (targets) or its grid variant, at true size."""
    m, w, h, s = board.margin_m, board.width_m, board.height_m, board.marker_size_m
    drawing = BoardDrawing(w + 2 * m, h + 2 * m, (m, m))
    items = drawing.items

    def at(x: float, y: float) -> tuple[float, float]:
        return x + m, y + m

    cell = s / (marker_cells(board.dictionary, board.marker_ids[0]).shape[0])
    if kind == "grid":
        items.extend(_grid(w, h, at))
    else:
        for name, (tx, ty) in board.targets.items():
            marker = board.target_marker_ids.get(name)
            cells = None if marker is None else marker_cells(board.dictionary, marker)
            size = board.target_marker_size_m
            items.extend(_target(name, *at(tx, ty), board.ring_radius_m(name), cells, size))
    centres = [(0.0, 0.0), (0.0, h), (w, h), (w, 0.0)]
    notes = ["origin (0, 0)", "+y", "", "+x"]
    for mid, (x, y), note in zip(board.marker_ids, centres, notes, strict=True):
        px, py = at(x, y)
        quiet = s / 2 + cell
        items.append(Rect(px - quiet, py - quiet, 2 * quiet, 2 * quiet, WHITE))
        items.extend(_marker_items(px, py, s, marker_cells(board.dictionary, mid)))
        label_y = py + s / 2 + 0.008 if y > 0 else py - s / 2 - 0.018
        items.append(Text(px, label_y, 0.01, f"{mid}  {note}".strip(), centred=True))
    ids = ", ".join(map(str, board.marker_ids))
    drawing.title = (
        f"deixis {kind} board: marker centres {w * 100:g} x {h * 100:g} cm, "
        f"ArUco {board.dictionary} {ids}, {s * 100:g} cm"
    )
    target_ids = [mid for mid, _ in board.target_markers().values()]
    if kind == "target" and target_ids:
        drawing.title += (
            f"; targets ArUco {', '.join(map(str, target_ids))}, "
            f"{board.target_marker_size_m * 100:g} cm"
        )
    paper = f"{drawing.width_m * 100:g} x {drawing.height_m * 100:g} cm"
    items.append(Text(m + w / 2, m / 2 + 0.004, 0.006, drawing.title, centred=True))
    items.append(
        Text(m + w / 2, m / 2 - 0.008, 0.006, f"print at 100 % (actual size) on {paper}", True)
    )
    items.extend(_scale_bar(m + w / 2 - 0.05, m + h + m / 2))
    return drawing


def _target(
    name: str,
    cx: float,
    cy: float,
    r: float,
    cells: NDArray[np.bool_] | None = None,
    size: float = 0.0,
) -> list[Item]:
    """A ring and its number; with ``cells`` the target's marker fills the ring (its centre is
    the target) and four ticks across the ring point at it, else a red dot and a cross do."""
    label = name[1:] if name[:1] == "T" and name[1:].isdigit() else name
    items: list[Item] = [Circle(cx, cy, r, 0.002)]
    if cells is None:
        arm = r + 0.006
        items += [
            Circle(cx, cy, max(r / 4, 0.002), 0.0, RED),
            Line(cx - arm, cy, cx + arm, cy, 0.0007),
            Line(cx, cy - arm, cx, cy + arm, 0.0007),
        ]
    else:
        a, b = r - 0.004, r + 0.008
        items += [
            Line(cx + a, cy, cx + b, cy, 0.001),
            Line(cx - a, cy, cx - b, cy, 0.001),
            Line(cx, cy + a, cx, cy + b, 0.001),
            Line(cx, cy - a, cx, cy - b, 0.001),
        ]
        quiet = size / 2 + size / cells.shape[0]
        items.append(Rect(cx - quiet, cy - quiet, 2 * quiet, 2 * quiet, WHITE))
        items.extend(_marker_items(cx, cy, size, cells))
    items.append(Text(cx + r + 0.004, cy + r - 0.01, 0.012, label))
    return items


def _grid(w: float, h: float, place: Place) -> list[Item]:
    """5 cm lines (10 cm ones darker) over the marker-centre rectangle, labelled in cm."""
    out: list[Item] = []
    step = 0.05
    nx, ny = round(w / step), round(h / step)
    for i in range(nx + 1):
        x = i * step
        major = i % 2 == 0
        (x0, y0), (x1, y1) = place(x, 0.0), place(x, h)
        out.append(Line(x0, y0, x1, y1, 0.0008 if major else 0.0004, INK if major else GREY))
        if major:
            out.append(Text(x0, y0 - 0.012, 0.006, f"{round(x * 100)}", centred=True))
    for j in range(ny + 1):
        y = j * step
        major = j % 2 == 0
        (x0, y0), (x1, y1) = place(0.0, y), place(w, y)
        out.append(Line(x0, y0, x1, y1, 0.0008 if major else 0.0004, INK if major else GREY))
        if major:
            out.append(Text(x0 - 0.012, y0 - 0.003, 0.006, f"{round(y * 100)}", centred=True))
    return out


def _scale_bar(x: float, y: float) -> list[Item]:
    """A 10 cm bar with 1 cm ticks, to check the print scale with a ruler."""
    out: list[Item] = [Line(x, y, x + 0.1, y, 0.0008)]
    for i in range(11):
        tick = 0.006 if i % 5 == 0 else 0.003
        out.append(Line(x + i * 0.01, y, x + i * 0.01, y + tick, 0.0006))
    out.append(Text(x + 0.05, y - 0.01, 0.006, "10 cm", centred=True))
    return out
