"""The blazepose backend with the bundled models (real onnxruntime, real photos): regions found by
the detector and then followed from the landmarks, lost bodies dropped at once, re-detection on
a schedule, bystanders refreshed less often, and unusable models named."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from schemas.pose import BLAZEPOSE33, LAYOUTS, People2D, Person2D
from services.pose.backends import BackendError, check_pose_settings, make_backend
from services.pose.backends.blazepose import BUNDLED_MODEL, BlazePoseBackend
from services.pose.tracker import Tracker
from settings import SettingsError, load_settings
from settings.pose import PoseSettings, TrackerSettings
from tests.helpers.paths import DATA


def rgb(name: str) -> NDArray[np.uint8]:
    bgr = cv2.imread(str(DATA / name), cv2.IMREAD_COLOR)
    assert bgr is not None, name
    return np.ascontiguousarray(bgr[:, :, ::-1])


def backend(**own: object) -> BlazePoseBackend:
    return BlazePoseBackend(PoseSettings(backend="blazepose", blazepose=own))


@pytest.fixture(scope="module")
def blaze() -> Iterator[BlazePoseBackend]:
    yield backend()


def test_registered_and_described(blaze: BlazePoseBackend) -> None:
    s = load_settings(overrides=["pose.backend=blazepose"], environ={})
    built = make_backend(s)
    assert built.name == "blazepose" and built.layout == "blazepose33"
    assert built.input_size(640, 480) == (256, 256)
    text = built.describe()
    assert BUNDLED_MODEL.name in text and "movenet_multipose_lightning.onnx" in text


def test_detects_once_then_follows_the_landmarks(blaze: BlazePoseBackend) -> None:
    blaze.reset()
    photo = rgb("messi5.jpg")
    before = blaze.detections
    (first,) = blaze.infer(photo)
    assert blaze.detections == before + 1
    assert [t.region.source for t in blaze.tracked] == ["hips"]
    for _ in range(3):  # same scene: the region follows the body, no detector run
        (again,) = blaze.infer(photo)
    assert blaze.detections == before + 1
    assert set(again.keypoints) <= set(BLAZEPOSE33)
    assert {"left_index", "right_index", "left_eye", "right_eye"} <= set(again.keypoints)
    for name in ("left_wrist", "right_wrist", "left_shoulder", "right_shoulder"):
        a, b = first.keypoints[name], again.keypoints[name]
        assert np.hypot(a.u - b.u, a.v - b.v) < 15, name
    assert again.score > 0.9
    # Valid on the wire in its own layout.
    People2D(
        camera_id="cam0",
        frame_seq=1,
        frame_stamp=0.0,
        stamp=0.0,
        width=548,
        height=342,
        layout=blaze.layout,
        backend=blaze.name,
        inference_ms=1.0,
        people=[again],
    )


def test_a_frame_without_the_body_drops_its_region_and_redetects(blaze: BlazePoseBackend) -> None:
    blaze.reset()
    photo = rgb("messi5.jpg")
    assert len(blaze.infer(photo)) == 1
    before = blaze.detections
    empty = np.full_like(photo, 90)
    # The region is still where Messi was; nothing of his may come back from it.
    assert blaze.infer(empty) == []
    assert blaze.tracked == [] and blaze.detections == before + 1  # looked again at once
    assert blaze.infer(empty) == [] and blaze.detections == before + 2  # nobody: every frame
    assert len(blaze.infer(photo)) == 1 and blaze.detections == before + 3


def test_the_detector_looks_for_newcomers_every_n_frames() -> None:
    b = backend(redetect_frames=2)
    photo = rgb("messi5.jpg")
    for _ in range(5):
        assert len(b.infer(photo)) == 1
    assert b.detections == 3  # frames 1, 3 and 5
    assert len(b.tracked) == 1  # the detection of the tracked person adds no second region


def test_bystanders_are_refreshed_every_other_frame_and_never_stale() -> None:
    b = backend(bystander_every=2)
    photo = rgb("basketball1.png")
    counts = [len(b.infer(photo)) for _ in range(4)]
    assert counts == [2, 1, 2, 1]
    assert len(b.tracked) == 2 and b.detections == 1
    every = backend(bystander_every=1)
    assert [len(every.infer(photo)) for _ in range(3)] == [2, 2, 2]
    # The operator, the larger region, comes first and is the one refreshed every frame.
    people = every.infer(photo)
    sides = [t.region.crop.side for t in every.tracked]
    assert sides[0] >= max(sides) / 1.25
    box = people[0].bbox
    assert every.tracked[0].box.tolist() == [box.x0, box.y0, box.x1, box.y1]


def test_max_people_and_a_new_image_size_start_over(blaze: BlazePoseBackend) -> None:
    two = backend(max_people=2)
    assert len(two.infer(rgb("vtest_frame600.png"))) == 2
    assert len(two.tracked) == 2
    assert len(two.infer(rgb("messi5.jpg"))) == 1  # another size: regions forgotten
    assert len(two.tracked) == 1


def test_low_visibility_landmarks_are_left_out() -> None:
    photo = rgb("basketball1.png")
    loose, strict = backend(min_visibility=0.5), backend(min_visibility=0.99)
    right_loose = max(loose.infer(photo), key=lambda p: p.bbox.x0)
    right_strict = max(strict.infer(photo), key=lambda p: p.bbox.x0)
    # The man cut off on the right: his legs and far arm are out of sight.
    assert len(right_strict.keypoints) < len(right_loose.keypoints) < len(BLAZEPOSE33)
    assert all(kp.score >= 0.99 for kp in right_strict.keypoints.values())
    assert all(0 <= kp.u < 640 and 0 <= kp.v < 480 for kp in right_loose.keypoints.values())


def test_the_tracker_keeps_ids_in_the_blazepose_layout(blaze: BlazePoseBackend) -> None:
    b = backend(bystander_every=1)
    tracker = Tracker(TrackerSettings(), LAYOUTS["blazepose33"])
    photo = rgb("basketball1.png")

    def left_to_right(people: list[Person2D]) -> list[int | None]:
        return [p.track_id for p in sorted(people, key=lambda p: p.bbox.x0 + p.bbox.x1)]

    ids = left_to_right(tracker.update(b.infer(photo)))
    assert len(set(ids)) == 2 and None not in ids
    for _ in range(2):
        assert left_to_right(tracker.update(b.infer(photo))) == ids


def test_unusable_models_and_settings_name_what_to_fix(tmp_path: Path) -> None:
    missing = tmp_path / "movenet-missing.onnx"
    s = load_settings(
        overrides=["pose.backend=blazepose", f"pose.blazepose.detector_model={missing}"],
        environ={},
    )
    with pytest.raises(BackendError, match=r"MoveNet.*movenet-missing\.onnx does not exist"):
        make_backend(s)
    for override, says in (
        ("pose.blazepose.max_peple=2", r"pose\.blazepose\.max_peple: unknown setting"),
        ("pose.blazepose.bystander_every=0", r"pose\.blazepose\.bystander_every: .*1"),
    ):
        s = load_settings(overrides=["pose.backend=blazepose", override], environ={})
        with pytest.raises(SettingsError, match=says):
            check_pose_settings(s)
        with pytest.raises(SettingsError, match=says):
            make_backend(s)
