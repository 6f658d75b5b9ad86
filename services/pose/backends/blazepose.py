"""The bundled BlazePose GHUM full landmark model (Apache-2.0): 33 landmarks with eyes and hand
points (index and pinky knuckles, thumb), top-down on a region per person, as MediaPipe tracks.

The landmark model sees one person in a 256 x 256 upright crop. A new person's region comes
from the bundled MoveNet's boxes (BlazePose's own detector does not convert to ONNX): an upright
square on the box, 1.25 x its long side. On the test photos that frames people better than a
region from MoveNet's hip and shoulder keypoints (wrists and elbows 2-10 px nearer the hand
labels), which are less exact than BlazePose's own. After that, each person's region follows
from their previous landmarks as in MediaPipe: centred on the hips, upright along
hip -> shoulders, sized by the model's body radius, or from the shoulders alone when the hips
are hidden (`services.pose.regions`). So a frame costs one landmark run per tracked person, and
the detector runs only when needed: when nobody is tracked, when a region is lost, and every
`redetect_frames` frames to find newcomers.

A region whose crop the model finds no body in (pose presence below `min_presence`) is dropped
at once and the detector looks again in the same frame: landmarks are never carried over from an
earlier frame. The operator (the largest region) is refreshed every frame, bystanders every
`bystander_every` frames; a bystander not refreshed is absent from that frame's people.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from schemas.pose import BLAZEPOSE33, Keypoint2D, Person2D
from schemas.sim import SimTruth
from services.pose.backends.base import PoseBackend
from services.pose.backends.movenet import BUNDLED_MODEL as MOVENET_MODEL
from services.pose.backends.movenet import MoveNetBackend
from services.pose.backends.onnx_session import (
    OnnxModel,
    TensorSpec,
    check_output_shape,
    open_model,
)
from services.pose.boxes import image_bbox, iou_matrix
from services.pose.regions import (
    Region,
    mid,
    region_from_alignment,
    region_from_box,
    region_from_shoulders,
)
from services.pose.topdown import RotatedCrop
from settings.base import Section
from settings.pose import PoseSettings

BUNDLED_MODEL = Path(__file__).resolve().parents[1] / "models" / "blazepose_landmark_full.onnx"
WHAT = "BlazePose landmark"
SIZE = 256
POINTS = 39  # 33 landmarks and 6 auxiliary (alignment) points
HIP_CENTRE, BODY_RADIUS = 33, 34  # MediaPipe's alignment points for the next region
VALUES = 5  # x, y, z (input pixels), visibility logit, presence logit
INPUT = TensorSpec(("tensor(float)",), 4, {0: 1, 1: SIZE, 2: SIZE, 3: 3})
LANDMARKS = TensorSpec(("tensor(float)",), 2, {0: 1, 1: POINTS * VALUES}, name="Identity")
PRESENCE = TensorSpec(("tensor(float)",), 2, {0: 1, 1: 1}, name="Identity_1")
#: A detection overlapping a tracked person this much is that person, not a newcomer.
TRACKED_IOU = 0.4
#: A new region whose person overlaps a tracked one this much is a duplicate of it.
DUPLICATE_IOU = 0.6
#: Another region must be this much larger than the operator's to take its place first.
OPERATOR_SWITCH = 1.25


def sigmoid(x: NDArray[np.float64]) -> NDArray[np.float64]:
    out: NDArray[np.float64] = 0.5 * (1.0 + np.tanh(0.5 * x))
    return out


@dataclass(frozen=True, slots=True)
class Landmarks:
    """One landmark run mapped back to the image: (39, 2) pixels, visibility and presence."""

    uv: NDArray[np.float64]
    visibility: NDArray[np.float64]
    presence: NDArray[np.float64]
    pose_presence: float

    @classmethod
    def decode(
        cls, raw: NDArray[np.floating], pose_presence: float, crop: RotatedCrop
    ) -> Landmarks:
        """The model's flat (195,) row, in continuous input pixels, -> image pixels."""
        rows = np.asarray(raw, dtype=np.float64).reshape(POINTS, VALUES)
        u, v = crop.to_original(rows[:, 0], rows[:, 1])
        return cls(
            np.stack([u, v], axis=1), sigmoid(rows[:, 3]), sigmoid(rows[:, 4]), pose_presence
        )

    def seen(self, min_visibility: float) -> NDArray[np.bool_]:
        """The 33 landmarks visible and present (the auxiliary points never count)."""
        ok = (self.visibility >= min_visibility) & (self.presence >= min_visibility)
        return np.asarray(ok[: len(BLAZEPOSE33)])

    def person(self, min_visibility: float, width: int, height: int) -> Person2D:
        """Visible landmarks inside the image, named; the box around them (or all 33)."""
        seen = self.seen(min_visibility)
        keypoints: dict[str, Keypoint2D] = {}
        for i, name in enumerate(BLAZEPOSE33):
            u, v = self.uv[i]
            if seen[i] and 0 <= u < width and 0 <= v < height:
                keypoints[name] = Keypoint2D(
                    u=float(u), v=float(v), score=float(self.visibility[i])
                )
        inside = [(kp.u, kp.v) for kp in keypoints.values()]
        us, vs = np.asarray(inside).T if inside else self.uv[: len(BLAZEPOSE33)].T
        score = float(np.clip(self.pose_presence, 0.0, 1.0))
        return Person2D(score=score, bbox=image_bbox(us, vs, width, height), keypoints=keypoints)

    def next_region(self, min_visibility: float, scale: float, last: Region) -> Region | None:
        """Where this person will be: MediaPipe's alignment points (33: mid-hip, 34: one body
        radius up) while the hips are seen, the shoulders alone when they are hidden; None
        without either (the region is lost)."""
        points = self.points(min_visibility)
        hips = mid(points, "left_hip", "right_hip")
        if hips is None:
            return region_from_shoulders(points, SIZE, scale, last.torso, last.crop.angle)
        shoulders = mid(points, "left_shoulder", "right_shoulder")
        torso = last.torso if shoulders is None else float(np.linalg.norm(shoulders - hips))
        return region_from_alignment(self.uv[HIP_CENTRE], self.uv[BODY_RADIUS], SIZE, scale, torso)

    def points(self, min_visibility: float) -> dict[str, tuple[float, float]]:
        """Visible landmarks by name, inside the image or not: what the next region follows."""
        seen = self.seen(min_visibility)
        return {
            name: (float(self.uv[i, 0]), float(self.uv[i, 1]))
            for i, name in enumerate(BLAZEPOSE33)
            if seen[i]
        }


@dataclass(slots=True)
class Tracked:
    """One person's region for the next frame, and their box when last seen."""

    region: Region
    box: NDArray[np.float64]


class BlazePoseSettings(Section):
    """`[pose.blazepose]`: the bundled BlazePose landmark model, top-down on tracked regions."""

    detector_model: str | None = Field(
        default=None, description="MoveNet ONNX that finds new people (default: the bundled one)"
    )
    min_presence: float = Field(
        default=0.5, ge=0, le=1, description="pose presence below it: region lost, re-detect"
    )
    min_visibility: float = Field(
        default=0.5,
        ge=0,
        le=1,
        description="landmarks less visible are left out (replaces pose.min_keypoint_score here)",
    )
    redetect_frames: int = Field(
        default=30, ge=1, description="the detector looks for newcomers at least this often"
    )
    max_people: int = Field(default=3, ge=1, le=6, description="regions tracked at once")
    bystander_every: int = Field(
        default=2,
        ge=1,
        description="frames between landmark runs on people other than the operator",
    )
    region_scale: float = Field(
        default=1.25, ge=1.0, le=2.0, description="crop side over the body's diameter (MediaPipe)"
    )


class BlazePoseBackend(PoseBackend):
    name = "blazepose"
    settings_class = BlazePoseSettings
    layout = "blazepose33"

    def __init__(self, settings: PoseSettings) -> None:
        self._s = settings
        self._own = settings.plugin_settings(type(self), BlazePoseSettings)
        self.model: OnnxModel = open_model(
            settings.model or BUNDLED_MODEL,
            WHAT,
            [INPUT],
            [LANDMARKS, PRESENCE],
            settings.onnx,
            settings.threads,
        )
        self._input = self.model.input_names[0]
        outs = self.model.run({self._input: np.zeros((1, SIZE, SIZE, 3), np.float32)})
        for index, spec in enumerate((LANDMARKS, PRESENCE)):
            check_output_shape(self.model, outs[index], spec, index)
        # The detector runs now and then, between landmark runs: its idle threads must not spin
        # against theirs (a detection frame took twice as long with both sessions spinning).
        quiet = settings.model_copy(
            update={"onnx": settings.onnx.model_copy(update={"spin": False})}
        )
        self.detector = MoveNetBackend(quiet, model_path=self._own.detector_model or MOVENET_MODEL)
        self.tracked: list[Tracked] = []
        self._frame = 0
        self._last_detect = -(10**9)
        self._size: tuple[int, int] | None = None
        #: Detector runs so far (tests and the log read it).
        self.detections = 0

    def reset(self) -> None:
        self.tracked = []
        self._last_detect = -(10**9)

    def landmarks(self, image: NDArray[np.uint8], crop: RotatedCrop) -> Landmarks:
        """One landmark run on one crop."""
        batch = crop.warp(image)[None].astype(np.float32) * np.float32(1.0 / 255.0)
        raw, presence = self.model.run({self._input: batch})
        return Landmarks.decode(raw[0], float(np.ravel(presence)[0]), crop)

    def _follow(
        self, image: NDArray[np.uint8], region: Region
    ) -> tuple[Person2D, Tracked | None] | None:
        """Landmarks in `region`: the person and their next region, or None when no body is
        there. The person without a next region: seen now, but without shoulders to follow."""
        height, width = image.shape[:2]
        found = self.landmarks(image, region.crop)
        if found.pose_presence < self._own.min_presence:
            return None
        person = found.person(self._own.min_visibility, width, height)
        nxt = found.next_region(self._own.min_visibility, self._own.region_scale, region)
        box = np.array([person.bbox.x0, person.bbox.y0, person.bbox.x1, person.bbox.y1])
        return person, None if nxt is None else Tracked(nxt, box)

    def _detect(self, image: NDArray[np.uint8]) -> list[Region]:
        """Regions for the detector's people not tracked already, best first."""
        self.detections += 1
        own = self._own
        tracked = [t.box for t in self.tracked]
        regions = []
        for det in self.detector.infer(image):
            b = det.bbox
            if _overlaps(np.array([b.x0, b.y0, b.x1, b.y1]), tracked, TRACKED_IOU):
                continue
            regions.append(region_from_box(b.x0, b.y0, b.x1, b.y1, SIZE, own.region_scale))
        return regions

    def infer(self, image: NDArray[np.uint8], truth: SimTruth | None = None) -> list[Person2D]:
        height, width = image.shape[:2]
        if self._size != (width, height):
            self.reset()
            self._size = (width, height)
        own = self._own
        self._frame += 1
        found: list[tuple[Person2D, Tracked | None]] = []
        kept: list[Tracked] = []
        lost = False
        for i, track in enumerate(self.tracked):
            if i > 0 and (self._frame + i) % own.bystander_every:
                kept.append(track)  # not refreshed this frame: no landmarks, no person
                continue
            result = self._follow(image, track.region)
            if result is None:
                lost = True
                continue
            found.append(result)
            if result[1] is None:
                lost = True
            else:
                kept.append(result[1])
        kept = _dedupe(kept)
        self.tracked = kept
        due = self._frame - self._last_detect >= own.redetect_frames
        if (not kept or lost or due) and len(kept) < own.max_people:
            self._last_detect = self._frame
            for region in self._detect(image):
                if len(self.tracked) >= own.max_people:
                    break
                result = self._follow(image, region)
                if result is None:
                    continue
                person, nxt = result
                box = np.array([person.bbox.x0, person.bbox.y0, person.bbox.x1, person.bbox.y1])
                if _overlaps(box, [t.box for t in self.tracked], DUPLICATE_IOU):
                    continue
                found.append(result)
                if nxt is not None:
                    self.tracked.append(nxt)
        self.tracked = _operator_first(self.tracked)
        return _order(found, self.tracked)

    def input_size(self, width: int, height: int) -> tuple[int, int]:
        """The per-person crop (the detector's input is in `describe`)."""
        return SIZE, SIZE

    def describe(self) -> str:
        own = self._own
        return (
            f"{self.name}: {self.model.describe()}, input {SIZE}x{SIZE}, up to "
            f"{own.max_people} people, detector every {own.redetect_frames} frames or when a "
            f"region is lost: {self.detector.describe()}"
        )


def _overlaps(box: NDArray[np.float64], others: list[NDArray[np.float64]], iou: float) -> bool:
    if not others:
        return False
    return bool(iou_matrix(box[None], np.stack(others)).max() >= iou)


def _dedupe(tracked: list[Tracked]) -> list[Tracked]:
    """Two regions that converged on one person: the first (operator first) stays."""
    out: list[Tracked] = []
    for t in tracked:
        if not _overlaps(t.box, [o.box for o in out], DUPLICATE_IOU):
            out.append(t)
    return out


def _operator_first(tracked: list[Tracked]) -> list[Tracked]:
    """The largest region first, but the current operator keeps the place unless another is
    clearly (OPERATOR_SWITCH x) larger: the operator is refreshed every frame."""
    if len(tracked) < 2:
        return tracked
    rest = sorted(tracked[1:], key=lambda t: -t.region.crop.side)
    if rest[0].region.crop.side > OPERATOR_SWITCH * tracked[0].region.crop.side:
        return [rest[0], tracked[0], *rest[1:]]
    return [tracked[0], *rest]


def _order(found: list[tuple[Person2D, Tracked | None]], tracked: list[Tracked]) -> list[Person2D]:
    """The frame's people in region order (operator first), people without a region last."""
    rank = {id(t): i for i, t in enumerate(tracked)}
    keyed = sorted(
        found, key=lambda pt: rank.get(id(pt[1]), len(rank)) if pt[1] is not None else len(rank)
    )
    return [p for p, _ in keyed]
