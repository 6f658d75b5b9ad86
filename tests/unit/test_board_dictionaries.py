"""The ArUco dictionary table the settings check boards with, against OpenCV's own."""

from __future__ import annotations

import subprocess
import sys

import cv2

from settings.board import DICTIONARY_SHAPES, dictionary_shape


def test_the_table_matches_opencvs_predefined_dictionaries() -> None:
    names = {n for n in dir(cv2.aruco) if n.startswith("DICT_")}
    assert set(DICTIONARY_SHAPES) <= names
    assert "DICT_4X4_250" in DICTIONARY_SHAPES
    for name in names:
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
        # A dictionary the table lacks (a newer OpenCV) is still read from cv2.
        assert dictionary_shape(name) == (int(d.bytesList.shape[0]), int(d.markerSize) + 2), name


def test_loading_the_demo_cell_does_not_import_cv2() -> None:
    code = "import sys; from settings import load_settings; load_settings(); print('cv2' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stderr
