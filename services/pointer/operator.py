"""Which person is the operator: the nearest one, or a fixed track, kept while it stays in view;
and which tracks are one operator when the pose model loses them and finds them again."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from schemas.pose import Person2D
from services.geometry import Intrinsics, deproject_keypoints, robust_depths
from services.pointer.locate import pixels_and_scores

FloatArray = NDArray[np.float64]


def shoulder_depth(
    person: Person2D, depth: NDArray[np.uint16], depth_scale: float, min_score: float
) -> float:
    """Median depth at the person's confident shoulders (or any keypoints); inf when unknown."""
    names: list[str] = [n for n in ("left_shoulder", "right_shoulder") if n in person.keypoints]
    if not names:
        names = list(person.keypoints)
    uv = [
        (person.keypoints[n].u, person.keypoints[n].v)
        for n in names
        if person.keypoints[n].score >= min_score
    ]
    if not uv:
        return float("inf")
    z = robust_depths(depth, depth_scale, np.asarray(uv, dtype=np.float64), 5)
    z = z[np.isfinite(z)]
    return float(np.median(z)) if z.size else float("inf")


class OperatorSelector:
    """`nearest`: the person closest to the camera, but stay with the current operator's track
    unless it is gone or someone is clearly (> `switch_margin_m`) nearer. `track`: one track id."""

    def __init__(
        self, mode: str, track_id: int | None = None, switch_margin_m: float = 0.3
    ) -> None:
        self._mode = mode
        self._track = track_id
        self._margin = switch_margin_m
        self.current_track: int | None = track_id

    def choose(
        self,
        people: list[Person2D],
        depth: NDArray[np.uint16],
        depth_scale: float,
        min_score: float,
    ) -> Person2D | None:
        if not people:
            return None
        if self._mode == "track":
            return next((p for p in people if p.track_id == self._track), None)
        depths = [shoulder_depth(p, depth, depth_scale, min_score) for p in people]
        best = int(np.argmin(depths))
        if self.current_track is not None:
            for i, p in enumerate(people):
                if p.track_id == self.current_track and depths[i] <= depths[best] + self._margin:
                    return p
        self.current_track = people[best].track_id
        return people[best]


def shoulders_centre(
    person: Person2D,
    intr: Intrinsics,
    depth: NDArray[np.uint16],
    depth_scale: float,
    min_score: float,
    window: int,
) -> FloatArray | None:
    """Where the person stands, as the mean of their confident shoulders deprojected (camera
    frame, metres); None when neither shoulder has a keypoint and depth."""
    uv, scores = pixels_and_scores(person, ("left_shoulder", "right_shoulder"))
    points, valid = deproject_keypoints(intr, depth, depth_scale, uv, scores, min_score, window)
    if not bool(valid.any()):
        return None
    centre: FloatArray = points[valid].mean(axis=0)
    return centre


class OperatorContinuity:
    """One operator across the pose tracker's tracks. The tracker ends a track once the model
    has missed the person for a few frames, and gives them a new id when it sees them again
    (BlazePose, on the simulated cell, loses the operator for up to 1.7 s between gestures and
    starts some 25 tracks in a 6-minute session). A new track that appears within `max_gap_s`
    of the operator's last sighting and within `max_move_m` of where they stood is the same
    person; any other new track, or one whose place is unknown, is a new operator.

    `observe` names the operator by their first track's id, so what is learned for one person
    is forgotten only when another takes the cell. Pure: ids, points and stamps in."""

    def __init__(self, max_move_m: float, max_gap_s: float) -> None:
        if not (max_move_m >= 0.0 and max_gap_s >= 0.0):
            raise ValueError("max_move_m and max_gap_s must be >= 0")
        self.max_move_m = max_move_m
        self.max_gap_s = max_gap_s
        self.operator: int | None = None
        self._tracks: set[int] = set()
        self._where: FloatArray | None = None
        self._seen = -math.inf

    def observe(self, track_id: int | None, where: FloatArray | None, stamp: float) -> int | None:
        """The operator's identity for this frame's chosen track (None without a track): the
        same as before for its tracks and for a re-found one, the track's own id for a new
        person."""
        if track_id is None:
            return self.operator
        if track_id not in self._tracks:
            if not self._same_person(where, stamp):
                self.operator = track_id
                self._tracks = set()
                self._where = None  # the last operator's place says nothing of this one's
            self._tracks.add(track_id)
        if where is not None:
            self._where = np.asarray(where, dtype=np.float64)
        self._seen = max(self._seen, stamp)
        return self.operator

    def identity_of(self, track_id: int) -> int:
        """The operator's identity if this track is one of theirs, else the track's own id."""
        if track_id in self._tracks and self.operator is not None:
            return self.operator
        return track_id

    def _same_person(self, where: FloatArray | None, stamp: float) -> bool:
        if self.operator is None or where is None or self._where is None:
            return False
        if stamp - self._seen > self.max_gap_s:
            return False
        return float(np.linalg.norm(np.asarray(where) - self._where)) <= self.max_move_m
