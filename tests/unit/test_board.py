"""The printable board: OpenCV finds markers 100-103 where the dpi puts them; the PDF is true size."""

from __future__ import annotations

import os
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from services.calibrate.board_layout import board_drawing
from services.calibrate.board_pdf import write_pdf
from services.calibrate.board_png import pixels_per_metre, render_png, write_png
from services.calibrate.markers import MarkerDetector
from settings.board import BoardConfig
from tests.helpers.processes import run_deixis

BOARD = BoardConfig()
#: No DEIXIS_* variables: they would be read as settings (./run test sets DEIXIS_REQUIRE_*).
ENV = {k: v for k, v in os.environ.items() if not k.startswith("DEIXIS_")}
POINTS_PER_CM = 72 / 2.54


def _check_geometry(rgb: NDArray[np.uint8], dpi: float, kind: str = "target") -> None:
    ppm = pixels_per_metre(dpi)
    found = MarkerDetector(BOARD.dictionary).detect(rgb)
    targets = BOARD.target_markers() if kind == "target" else {}
    assert sorted(found) == sorted([*(mid for mid, _ in targets.values()), 100, 101, 102, 103])
    c = {mid: q.mean(axis=0) for mid, q in found.items()}
    # Each target's marker is centred on the target, at its own size.
    for mid, (x, y) in targets.values():
        assert np.allclose(c[mid] - c[100], [x * ppm, -y * ppm], atol=1.0)
        sides = np.linalg.norm(found[mid] - np.roll(found[mid], -1, axis=0), axis=1)
        assert np.allclose(sides, BOARD.target_marker_size_m * ppm, atol=1.5)
        found.pop(mid)
    # Image y grows downward: 101 and 102 are above 100 and 103.
    assert np.allclose(c[103] - c[100], [BOARD.width_m * ppm, 0], atol=1.0)
    assert np.allclose(c[101] - c[100], [0, -BOARD.height_m * ppm], atol=1.0)
    assert np.allclose(c[102] - c[101], [BOARD.width_m * ppm, 0], atol=1.0)
    margin = BOARD.margin_m * ppm
    assert np.allclose(c[100], [margin - 0.5, rgb.shape[0] - margin - 0.5], atol=1.0)
    for quad in found.values():
        sides = np.linalg.norm(quad - np.roll(quad, -1, axis=0), axis=1)
        assert np.allclose(sides, BOARD.marker_size_m * ppm, atol=1.5)


@pytest.mark.parametrize("kind", ["target", "grid"])
@pytest.mark.parametrize("dpi", [40.0, 72.0])
def test_png_markers_are_at_the_right_pixel_distances(kind: str, dpi: float) -> None:
    img = render_png(board_drawing(BOARD, kind), dpi)  # type: ignore[arg-type]
    ppm = pixels_per_metre(dpi)
    assert img.shape[:2] == (round(0.74 * ppm), round(0.94 * ppm))
    _check_geometry(img, dpi, kind)


def test_png_records_its_dpi(tmp_path: Path) -> None:
    path = write_png(tmp_path / "b.png", board_drawing(BOARD), 50.0)
    data = path.read_bytes()
    i = data.index(b"pHYs")
    ppm_x = int.from_bytes(data[i + 4 : i + 8], "big")
    assert ppm_x == round(pixels_per_metre(50.0))
    ppm = pixels_per_metre(50.0)
    img = cv2.imread(str(path))
    assert img is not None and img.shape == (round(0.74 * ppm), round(0.94 * ppm), 3)


def _media_boxes(pdf: bytes) -> list[tuple[float, float]]:
    boxes = re.findall(rb"/MediaBox \[0 0 ([\d.]+) ([\d.]+)\]", pdf)
    return [(float(w) / POINTS_PER_CM, float(h) / POINTS_PER_CM) for w, h in boxes]


def test_pdf_page_is_94_by_74_cm_and_renders_the_markers_in_place(tmp_path: Path) -> None:
    path = write_pdf(tmp_path / "b.pdf", board_drawing(BOARD))
    (size,) = _media_boxes(path.read_bytes())
    # 80 x 60 cm between the marker centres plus a 7 cm margin on every side.
    assert size == pytest.approx((94.0, 74.0), abs=0.001)
    pdfium = pytest.importorskip("pypdfium2")
    page = pdfium.PdfDocument(str(path))[0]
    assert (page.get_width() / POINTS_PER_CM, page.get_height() / POINTS_PER_CM) == pytest.approx(
        (94.0, 74.0), abs=0.001
    )
    dpi = 50.0
    rgb = np.ascontiguousarray(page.render(scale=dpi / 72).to_numpy()[:, :, :3][:, :, ::-1])
    _check_geometry(rgb, dpi)


def test_tiled_pdf_covers_the_board_with_a4_sheets(tmp_path: Path) -> None:
    path = write_pdf(tmp_path / "t.pdf", board_drawing(BOARD, "grid"), "a4")
    sizes = _media_boxes(path.read_bytes())
    assert len(sizes) == 15  # 5 x 3 portrait sheets, 19 x 27.7 cm printable each
    assert all(s == pytest.approx((21.0, 29.7), abs=0.001) for s in sizes)
    a3 = _media_boxes(write_pdf(tmp_path / "a3.pdf", board_drawing(BOARD), "a3").read_bytes())
    assert len(a3) == 8 and all(s == pytest.approx((29.7, 42.0), abs=0.001) for s in a3)


def test_the_board_command_writes_png_and_pdf(tmp_path: Path) -> None:
    png = tmp_path / "board.png"
    result = run_deixis("board", "--out", str(png), "--dpi", "40", env=ENV, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "94 x 74 cm at 40 dpi" in result.stdout
    img = cv2.imread(str(png))
    assert img is not None
    _check_geometry(np.asarray(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), np.uint8), 40.0)
    pdf = tmp_path / "board.pdf"
    result = run_deixis(
        "board", "--kind", "grid", "--out", str(pdf), "--tile", "a3", env=ENV, timeout=60
    )
    assert result.returncode == 0, result.stderr
    assert pdf.read_bytes().startswith(b"%PDF-1.4")
    bad = run_deixis("board", "--out", str(tmp_path / "board.svg"), env=ENV, timeout=60)
    assert bad.returncode == 2 and ".pdf or .png" in bad.stderr
