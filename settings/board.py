"""The printed board: corner markers 100-103 and the numbered targets, as the cell file says.

The calibrators, the printout, the simulation and the evaluation all read this one description.
"""

from __future__ import annotations

import math
from functools import cache

from pydantic import Field, model_validator

from settings.base import Section, Vec2

#: Printed size of the target markers. At 6 cm a far one is ~13 px across (2 px a bit) and the
#: simulated 640x480 camera never decodes some ids from some poses; 6.5 cm was the smallest
#: found everywhere from six poses; 7 cm leaves a margin for a real camera's blur and still
#: sits between the targets.
TARGET_MARKER_SIZE_M = 0.07


#: OpenCV's predefined ArUco dictionaries: (markers, cells across with the border). Checking a
#: cell file needs no cv2 then (its import costs every command a third of a second);
#: tests/unit/test_board_dictionaries.py holds the table to OpenCV's.
DICTIONARY_SHAPES: dict[str, tuple[int, int]] = {
    "DICT_4X4_100": (100, 6),
    "DICT_4X4_1000": (1000, 6),
    "DICT_4X4_250": (250, 6),
    "DICT_4X4_50": (50, 6),
    "DICT_5X5_100": (100, 7),
    "DICT_5X5_1000": (1000, 7),
    "DICT_5X5_250": (250, 7),
    "DICT_5X5_50": (50, 7),
    "DICT_6X6_100": (100, 8),
    "DICT_6X6_1000": (1000, 8),
    "DICT_6X6_250": (250, 8),
    "DICT_6X6_50": (50, 8),
    "DICT_7X7_100": (100, 9),
    "DICT_7X7_1000": (1000, 9),
    "DICT_7X7_250": (250, 9),
    "DICT_7X7_50": (50, 9),
    "DICT_APRILTAG_16H5": (30, 6),
    "DICT_APRILTAG_16h5": (30, 6),
    "DICT_APRILTAG_25H9": (35, 7),
    "DICT_APRILTAG_25h9": (35, 7),
    "DICT_APRILTAG_36H10": (2320, 8),
    "DICT_APRILTAG_36H11": (587, 8),
    "DICT_APRILTAG_36h10": (2320, 8),
    "DICT_APRILTAG_36h11": (587, 8),
    "DICT_ARUCO_MIP_36H12": (250, 8),
    "DICT_ARUCO_MIP_36h12": (250, 8),
    "DICT_ARUCO_ORIGINAL": (1024, 7),
}


@cache
def dictionary_shape(name: str) -> tuple[int, int]:
    """(markers in an OpenCV ArUco dictionary, cells across one with its black border);
    cv2 is loaded only for a dictionary the table does not know."""
    if name in DICTIONARY_SHAPES:
        return DICTIONARY_SHAPES[name]
    import cv2

    try:
        code = getattr(cv2.aruco, name)
    except AttributeError as exc:
        raise ValueError(f"unknown ArUco dictionary {name!r}") from exc
    d = cv2.aruco.getPredefinedDictionary(code)
    return int(d.bytesList.shape[0]), int(d.markerSize) + 2


def _default_targets() -> dict[str, Vec2]:
    # Three rows spread over the 80x60 cm area, clear of the corner markers (workplane metres).
    return {
        "T1": (0.12, 0.12),
        "T2": (0.32, 0.12),
        "T3": (0.50, 0.12),
        "T4": (0.68, 0.12),
        "T5": (0.22, 0.30),
        "T6": (0.40, 0.30),
        "T7": (0.58, 0.30),
        "T8": (0.12, 0.45),
        "T9": (0.40, 0.45),
        "T10": (0.68, 0.45),
    }


def _default_target_marker_ids() -> dict[str, int]:
    return {f"T{i}": i for i in range(1, 11)}


class BoardConfig(Section):
    """The printed 80x60 cm target board: corner markers 100-103 and the numbered targets.

    Each target in ``target_marker_ids`` carries an ArUco marker (same dictionary) centred on
    it, so a live cell can measure where its targets really are; the ring around the marker
    and the number beside it show people what to point at.
    """

    width_m: float = Field(default=0.80, gt=0, description="marker 100 -> 103 centre distance")
    height_m: float = Field(default=0.60, gt=0, description="marker 100 -> 101 centre distance")
    marker_size_m: float = Field(default=0.08, gt=0)
    marker_ids: tuple[int, int, int, int] = (100, 101, 102, 103)
    dictionary: str = "DICT_ARUCO_ORIGINAL"
    margin_m: float = Field(default=0.07, ge=0, description="paper beyond the marker centres")
    targets: dict[str, Vec2] = Field(default_factory=_default_targets)
    target_radius_m: float = Field(
        default=0.022, gt=0, description="ring radius; at least enough to enclose the marker"
    )
    target_marker_ids: dict[str, int] = Field(
        default_factory=_default_target_marker_ids,
        description="ArUco id printed at a target's centre; a target left out has no marker",
    )
    target_marker_size_m: float = Field(default=TARGET_MARKER_SIZE_M, gt=0)

    def quiet_size_m(self, size_m: float) -> float:
        """A marker's printed square with its white quiet zone, one cell on each side."""
        cells = dictionary_shape(self.dictionary)[1]
        return size_m * (cells + 2) / cells

    def ring_radius_m(self, name: str) -> float:
        """The target's ring: ``target_radius_m``, widened to clear its marker's quiet zone."""
        if name not in self.target_marker_ids:
            return self.target_radius_m
        clear = self.quiet_size_m(self.target_marker_size_m) / math.sqrt(2.0) + 0.003
        return max(self.target_radius_m, clear)

    def target_markers(self) -> dict[str, tuple[int, Vec2]]:
        """Target name -> (its marker id, its centre in the workplane), board order."""
        return {
            name: (self.target_marker_ids[name], xy)
            for name, xy in self.targets.items()
            if name in self.target_marker_ids
        }

    @model_validator(mode="after")
    def _markers_fit(self) -> BoardConfig:
        unknown = sorted(set(self.target_marker_ids) - set(self.targets))
        if unknown:
            raise ValueError(
                f"target_marker_ids names targets {unknown} that are not in targets "
                f"{sorted(self.targets)}"
            )
        ids = list(self.target_marker_ids.values())
        every = [*self.marker_ids, *ids]
        if len(set(self.marker_ids)) != len(self.marker_ids):
            raise ValueError(f"marker_ids must differ from each other, got {self.marker_ids}")
        dupes = sorted({i for i in ids if ids.count(i) > 1})
        if dupes:
            raise ValueError(f"target_marker_ids must be unique, {dupes} used more than once")
        clash = sorted(set(ids) & set(self.marker_ids))
        if clash:
            raise ValueError(
                f"target_marker_ids {clash} are corner marker ids {list(self.marker_ids)}: "
                "the calibration would mistake a target for a corner"
            )
        count = dictionary_shape(self.dictionary)[0]
        bad = [i for i in every if not 0 <= i < count]
        if bad:
            raise ValueError(f"marker ids {bad} are not in {self.dictionary} (0..{count - 1})")
        w, h = self.width_m, self.height_m
        corners = [(0.0, 0.0), (0.0, h), (w, h), (w, 0.0)]
        squares = [
            (f"corner marker {mid}", xy, self.quiet_size_m(self.marker_size_m))
            for mid, xy in zip(self.marker_ids, corners, strict=True)
        ]
        tq = self.quiet_size_m(self.target_marker_size_m)
        squares += [
            (f"target {n} (marker {mid})", xy, tq) for n, (mid, xy) in self.target_markers().items()
        ]
        m = self.margin_m
        for k, (name, (x, y), size) in enumerate(squares):
            r = size / 2
            if min(x, y) - r < -m or x + r > w + m or y + r > h + m:
                raise ValueError(
                    f"{name} with its quiet zone ({size * 100:.1f} cm) is off the paper"
                )
            for other, (ox, oy), osize in squares[:k]:
                reach = (size + osize) / 2
                if abs(x - ox) < reach and abs(y - oy) < reach:
                    raise ValueError(
                        f"{name} overlaps {other}: with their quiet zones the markers need "
                        f"{reach * 100:.1f} cm between centres along x or y; move the target "
                        "or make target_marker_size_m smaller"
                    )
        return self
