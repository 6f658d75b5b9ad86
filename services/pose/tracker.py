"""Stable person ids across frames, so the pointer can stay with one operator while others pass.

Light by design (no motion model, no appearance): each frame's persons are matched greedily to the
live tracks, best pair first, by box overlap (IoU) and by the mean distance between the keypoints
both have, in units of the track's box size. Keypoints separate two people whose boxes overlap as
one walks behind the other. A track unseen for more than `max_misses` frames ends; ids are never
reused. Every backend's output goes through it, so ids mean the same whatever the backend.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from schemas.pose import COCO17, Person2D
from services.pose.boxes import iou_matrix
from settings.pose import TrackerSettings

#: Keypoints in common needed before their distance counts.
MIN_COMMON_KEYPOINTS = 2


@dataclass
class Track:
    id: int
    box: NDArray[np.float64]  # x0, y0, x1, y1
    points: NDArray[np.float64]  # (K, 2), NaN where the keypoint was not seen
    misses: int = 0
    hits: int = 1


def _box(person: Person2D) -> NDArray[np.float64]:
    b = person.bbox
    return np.array([b.x0, b.y0, b.x1, b.y1], dtype=np.float64)


def _points(person: Person2D, names: tuple[str, ...]) -> NDArray[np.float64]:
    out = np.full((len(names), 2), np.nan)
    for i, name in enumerate(names):
        kp = person.keypoints.get(name)
        if kp is not None:
            out[i] = (kp.u, kp.v)
    return out


def keypoint_distance(a: NDArray[np.float64], b: NDArray[np.float64], scale: float) -> float | None:
    """Mean distance over the keypoints both have, divided by `scale`; None if too few."""
    both = ~(np.isnan(a[:, 0]) | np.isnan(b[:, 0]))
    if int(both.sum()) < MIN_COMMON_KEYPOINTS or scale <= 0:
        return None
    return float(np.linalg.norm(a[both] - b[both], axis=1).mean() / scale)


class Tracker:
    """`update(people)` returns the same persons, in the same order, with `track_id` set."""

    def __init__(self, settings: TrackerSettings, names: tuple[str, ...] = COCO17) -> None:
        self._s = settings
        self._names = names
        self.tracks: list[Track] = []
        self._next_id = 1

    def similarity(
        self, track: Track, box: NDArray[np.float64], points: NDArray[np.float64], iou: float
    ) -> float | None:
        """Match score in [0, 1] (higher is better), or None when the pair is gated out."""
        w, h = track.box[2] - track.box[0], track.box[3] - track.box[1]
        scale = float(np.sqrt(max(w, 1.0) * max(h, 1.0)))
        dist = keypoint_distance(track.points, points, scale)
        if dist is None:
            return iou if iou >= self._s.min_iou else None
        if dist > self._s.max_keypoint_distance:
            return None
        close = 1.0 - dist / self._s.max_keypoint_distance
        return 0.5 * iou + 0.5 * close

    def update(self, people: list[Person2D]) -> list[Person2D]:
        boxes = [_box(p) for p in people]
        points = [_points(p, self._names) for p in people]
        ious = (
            iou_matrix(np.stack([t.box for t in self.tracks]), np.stack(boxes))
            if self.tracks and people
            else np.zeros((len(self.tracks), len(people)))
        )
        pairs: list[tuple[float, int, int]] = []
        for ti, track in enumerate(self.tracks):
            for di in range(len(people)):
                score = self.similarity(track, boxes[di], points[di], float(ious[ti, di]))
                if score is not None:
                    pairs.append((score, ti, di))
        pairs.sort(key=lambda p: (-p[0], p[1], p[2]))
        assigned: dict[int, int] = {}  # detection -> track index
        used: set[int] = set()
        for _, ti, di in pairs:
            if ti in used or di in assigned:
                continue
            assigned[di] = ti
            used.add(ti)
        ids: list[int] = []
        n_old = len(self.tracks)
        for di in range(len(people)):
            match = assigned.get(di)
            if match is None:
                track = Track(self._next_id, boxes[di], points[di])
                self._next_id += 1
                self.tracks.append(track)
            else:
                track = self.tracks[match]
                track.box, track.points = boxes[di], points[di]
                track.misses = 0
                track.hits += 1
            ids.append(track.id)
        for ti in range(n_old):
            if ti not in used:
                self.tracks[ti].misses += 1
        self.tracks = [t for t in self.tracks if t.misses <= self._s.max_misses]
        return [p.model_copy(update={"track_id": tid}) for p, tid in zip(people, ids, strict=True)]
