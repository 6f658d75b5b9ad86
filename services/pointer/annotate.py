"""The annotated view: workspace borders, arm rays and pointed points drawn on the frame's colour."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from services.geometry import Intrinsics, project
from services.pointer.locate import HandHit
from services.workspace.model import WorkspaceModel

HAND_COLOURS = {"right": (255, 80, 40), "left": (40, 160, 255)}  # RGB


def _px(intr: Intrinsics, point: NDArray[np.float64]) -> tuple[int, int]:
    uv = project(intr, point)[0]
    return round(float(uv[0])), round(float(uv[1]))


def draw_projection(
    rgb: NDArray[np.uint8],
    intr: Intrinsics,
    workspace: WorkspaceModel,
    hits: dict[str, HandHit],
    smoothed: dict[str, NDArray[np.float64] | None],
) -> NDArray[np.uint8]:
    """A copy of `rgb` with the overlay; pure, so it can be tested and run off the hot path."""
    img = np.ascontiguousarray(rgb.copy())
    corners = np.array([_px(intr, c) for c in workspace.corners], dtype=np.int32)
    cv2.polylines(img, [corners.reshape(-1, 1, 2)], True, (255, 255, 0), 2, cv2.LINE_AA)
    for hand, hit in hits.items():
        colour = HAND_COLOURS.get(hand, (255, 255, 255))
        if hit.shoulder is not None and hit.wrist is not None:
            cv2.arrowedLine(
                img,
                _px(intr, hit.shoulder),
                _px(intr, hit.wrist),
                colour,
                2,
                cv2.LINE_AA,
                tipLength=0.2,
            )
        if hit.point is not None and hit.wrist is not None:
            cv2.line(img, _px(intr, hit.wrist), _px(intr, hit.point), colour, 1, cv2.LINE_AA)
        point = smoothed.get(hand)
        if point is not None:
            centre = _px(intr, point)
            cv2.circle(img, centre, 7, colour, -1, cv2.LINE_AA)
            cv2.circle(img, centre, 18, colour, 2, cv2.LINE_AA)
    return img
