"""The board's target markers: what the settings accept, and that the printouts carry them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from services.calibrate.board_layout import board_drawing
from services.calibrate.board_pdf import write_pdf
from services.calibrate.board_png import pixels_per_metre, write_png
from settings.board import BoardConfig

CORNERS = [100, 101, 102, 103]
TARGETS = list(range(1, 11))


def _ids(rgb: np.ndarray[Any, Any]) -> list[int]:
    """Decoded with plain cv2.aruco, as any ArUco tool would."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_ARUCO_ORIGINAL)
    _, ids, _ = cv2.aruco.ArucoDetector(dictionary).detectMarkers(
        cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    )
    return sorted(int(i) for i in ids.ravel()) if ids is not None else []


def test_default_targets_carry_markers_1_to_10() -> None:
    board = BoardConfig()
    assert board.target_marker_ids == {f"T{i}": i for i in TARGETS}
    assert board.target_marker_size_m == 0.07
    assert board.target_markers()["T7"] == (7, (0.58, 0.30))
    # The ring clears the marker's quiet zone (9 / 7 of 7 cm, corner to corner).
    assert board.ring_radius_m("T1") > 0.07 * 9 / 7 / np.sqrt(2)


def _read_png(path: Path) -> np.ndarray[Any, Any]:
    bgr = cv2.imread(str(path))
    assert bgr is not None
    return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


def test_png_and_pdf_carry_the_target_and_corner_markers(tmp_path: Path) -> None:
    dpi = 40.0
    board = BoardConfig()
    rgb = _read_png(write_png(tmp_path / "board.png", board_drawing(board), dpi))
    assert _ids(rgb) == TARGETS + CORNERS
    # The ring stays, around the marker (looked at 45 degrees up-right, between the ticks).
    ppm = pixels_per_metre(dpi)
    x, y = board.targets["T6"]
    r = board.ring_radius_m("T6") / np.sqrt(2)
    u, v = (x + board.margin_m + r) * ppm, rgb.shape[0] - (y + board.margin_m + r) * ppm
    assert rgb[round(v), round(u)].max() < 128
    grid = _read_png(write_png(tmp_path / "grid.png", board_drawing(board, "grid"), dpi))
    assert _ids(grid) == CORNERS  # the grid board has no targets
    pdfium = pytest.importorskip("pypdfium2")
    pdf = write_pdf(tmp_path / "board.pdf", board_drawing(board))
    page = pdfium.PdfDocument(str(pdf))[0]
    rendered = np.ascontiguousarray(page.render(scale=dpi / 72).to_numpy()[:, :, :3][:, :, ::-1])
    assert _ids(rendered) == TARGETS + CORNERS
    assert b"targets ArUco 1, 2, 3" in pdf.read_bytes()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"target_marker_ids": {"T1": 1, "T2": 1}}, r"must be unique, \[1\] used more"),
        ({"target_marker_ids": {"T1": 101}}, r"\[101\] are corner marker ids"),
        ({"target_marker_ids": {"T11": 11}}, r"names targets \['T11'\] that are not in"),
        ({"target_marker_ids": {"T1": 1024}}, r"\[1024\] are not in DICT_ARUCO_ORIGINAL"),
        ({"target_marker_ids": {"T1": -1}}, r"\[-1\] are not in DICT_ARUCO_ORIGINAL"),
        ({"marker_ids": (100, 100, 102, 103)}, "marker_ids must differ"),
        ({"target_marker_size_m": 0.11}, "target T1 .marker 1. overlaps corner marker 100"),
        (
            {
                "targets": {"A": (0.3, 0.3), "B": (0.36, 0.25)},
                "target_marker_ids": {"A": 1, "B": 2},
            },
            r"target B \(marker 2\) overlaps target A \(marker 1\).* need 9.0 cm between",
        ),
        ({"targets": {"T1": (0.9, 0.3)}, "target_marker_ids": {"T1": 1}}, "off the paper"),
        ({"dictionary": "DICT_NOPE"}, "unknown ArUco dictionary 'DICT_NOPE'"),
    ],
)
def test_bad_target_markers_are_refused_with_the_reason(
    change: dict[str, Any], message: str
) -> None:
    with pytest.raises(ValidationError, match=message):
        BoardConfig.model_validate(change)


def test_other_layouts_are_accepted() -> None:
    # Custom targets, some without a marker; a 4x4 dictionary (its quiet zone is 1/6).
    b = BoardConfig.model_validate(
        {"targets": {"A": (0.2, 0.2), "B": (0.6, 0.4)}, "target_marker_ids": {"A": 7}}
    )
    assert b.target_markers() == {"A": (7, (0.2, 0.2))}
    assert b.ring_radius_m("B") == b.target_radius_m
    small = BoardConfig.model_validate(
        {"dictionary": "DICT_4X4_50", "marker_ids": [40, 41, 42, 43]}
    )
    assert small.quiet_size_m(0.06) == pytest.approx(0.08)
