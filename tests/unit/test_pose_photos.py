"""The bundled MoveNet and BlazePose on real photos: people found, arm keypoints near the
HAND-LABELLED positions in tests/helpers/pose_labels.py (see there for how they were labelled and
the tolerances). Each BlazePose test starts from a fresh state, as a first video frame."""

from __future__ import annotations

import math
from collections.abc import Iterator

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from schemas.pose import Person2D
from services.pose.backends.blazepose import BlazePoseBackend
from services.pose.backends.movenet import MoveNetBackend
from settings.pose import PoseSettings
from tests.helpers.paths import DATA
from tests.helpers.pose_labels import (
    BASKETBALL1_LEFT,
    BASKETBALL2_LEFT,
    BASKETBALL_RIGHT_BOX,
    MESSI,
    VTEST_BOXES,
    Labels,
    tolerance,
)


@pytest.fixture(scope="module")
def movenet() -> Iterator[MoveNetBackend]:
    yield MoveNetBackend(PoseSettings(backend="movenet"))


@pytest.fixture(scope="module")
def blazepose() -> Iterator[BlazePoseBackend]:
    yield BlazePoseBackend(PoseSettings(backend="blazepose", blazepose={"max_people": 6}))


def rgb(name: str) -> NDArray[np.uint8]:
    bgr = cv2.imread(str(DATA / name), cv2.IMREAD_COLOR)
    assert bgr is not None, name
    return np.ascontiguousarray(bgr[:, :, ::-1])


def centre(p: Person2D) -> tuple[float, float]:
    return (p.bbox.x0 + p.bbox.x1) / 2, (p.bbox.y0 + p.bbox.y1) / 2


def assert_near_labels(
    person: Person2D, labels: Labels, offset: tuple[float, float] = (0, 0)
) -> None:
    misses = []
    for name, (u, v) in labels.items():
        kp = person.keypoints.get(name)
        if kp is None:
            misses.append(f"{name} missing")
            continue
        d = math.dist((kp.u, kp.v), (u + offset[0], v + offset[1]))
        if d > tolerance(name):
            misses.append(f"{name} at ({kp.u:.0f}, {kp.v:.0f}), {d:.0f} px from the label")
    assert not misses, "; ".join(misses)


def pedestrians_matched(people: list[Person2D]) -> set[int]:
    """The labelled vtest boxes the people fall in; each person in exactly one, none twice."""
    matched: set[int] = set()
    for p in people:
        cx, cy = centre(p)
        hits = [
            i
            for i, (x0, y0, x1, y1) in enumerate(VTEST_BOXES)
            if x0 - 15 <= cx <= x1 + 15 and y0 - 15 <= cy <= y1 + 15
        ]
        assert len(hits) == 1, f"person at ({cx:.0f}, {cy:.0f}) matches labelled boxes {hits}"
        assert hits[0] not in matched, "two detections of one pedestrian"
        matched.add(hits[0])
    return matched


def test_messi_one_person_arms_where_labelled(movenet: MoveNetBackend) -> None:
    people = movenet.infer(rgb("messi5.jpg"))
    assert len(people) == 1
    assert people[0].score > 0.5
    assert_near_labels(people[0], MESSI)


@pytest.mark.parametrize(
    ("photo", "labels"),
    [("basketball1.png", BASKETBALL1_LEFT), ("basketball2.png", BASKETBALL2_LEFT)],
)
def test_basketball_two_people_left_man_arms_where_labelled(
    movenet: MoveNetBackend, photo: str, labels: Labels
) -> None:
    people = movenet.infer(rgb(photo))  # greyscale PNGs, read as 3 channels
    assert len(people) == 2
    left = min(people, key=lambda p: centre(p)[0])
    right = max(people, key=lambda p: centre(p)[0])
    assert_near_labels(left, labels)
    x0, y0, x1, y1 = BASKETBALL_RIGHT_BOX
    cx, cy = centre(right)
    assert x0 <= cx <= x1 and y0 <= cy <= y1  # the cut-off man on the right


def test_vtest_finds_the_pedestrians_and_nothing_else(movenet: MoveNetBackend) -> None:
    matched = pedestrians_matched(movenet.infer(rgb("vtest_frame600.png")))
    # Five of the six; the sixth, about 70 px tall at the far left, is beyond MoveNet Lightning.
    assert len(matched) >= 5, matched


def test_padding_and_offset_are_undone(movenet: MoveNetBackend) -> None:
    """The photo pasted into a portrait canvas: another input size (256x192) with 10 px bars
    left and right (35 original px), and every keypoint must move by the paste offset."""
    photo = rgb("messi5.jpg")
    canvas = np.zeros((900, 600, 3), np.uint8)
    canvas[300:642, 30:578] = photo
    assert movenet.input_size(600, 900) == (256, 192)
    assert movenet.letterbox(600, 900).pad_x == 10
    people = movenet.infer(canvas)
    assert len(people) == 1
    assert_near_labels(people[0], MESSI, offset=(30, 300))


def test_blank_frame_has_nobody(movenet: MoveNetBackend) -> None:
    assert movenet.infer(np.full((480, 640, 3), 90, np.uint8)) == []


def test_blazepose_messi_one_person_arms_where_labelled(blazepose: BlazePoseBackend) -> None:
    blazepose.reset()
    people = blazepose.infer(rgb("messi5.jpg"))
    assert len(people) == 1
    assert people[0].score > 0.5
    assert_near_labels(people[0], MESSI)
    assert {"left_index", "right_index"} <= set(people[0].keypoints)


@pytest.mark.parametrize(
    ("photo", "labels"),
    [("basketball1.png", BASKETBALL1_LEFT), ("basketball2.png", BASKETBALL2_LEFT)],
)
def test_blazepose_basketball_two_people_left_man_arms_where_labelled(
    blazepose: BlazePoseBackend, photo: str, labels: Labels
) -> None:
    blazepose.reset()
    people = blazepose.infer(rgb(photo))
    assert len(people) == 2
    left = min(people, key=lambda p: centre(p)[0])
    right = max(people, key=lambda p: centre(p)[0])
    assert_near_labels(left, labels)
    x0, y0, x1, y1 = BASKETBALL_RIGHT_BOX
    cx, cy = centre(right)
    assert x0 <= cx <= x1 and y0 <= cy <= y1


def test_blazepose_vtest_each_person_is_one_pedestrian(blazepose: BlazePoseBackend) -> None:
    blazepose.reset()
    matched = pedestrians_matched(blazepose.infer(rgb("vtest_frame600.png")))
    # One landmark run per person MoveNet boxes: its five (the sixth is beyond it).
    assert len(matched) >= 5, matched


def test_blazepose_padding_and_offset_are_undone(blazepose: BlazePoseBackend) -> None:
    blazepose.reset()
    canvas = np.zeros((900, 600, 3), np.uint8)
    canvas[300:642, 30:578] = rgb("messi5.jpg")
    people = blazepose.infer(canvas)
    assert len(people) == 1
    assert_near_labels(people[0], MESSI, offset=(30, 300))


def test_blazepose_blank_frame_has_nobody(blazepose: BlazePoseBackend) -> None:
    blazepose.reset()
    assert blazepose.infer(np.full((480, 640, 3), 90, np.uint8)) == []
