"""Which person is the operator: the nearest one, or a fixed track, kept while it stays in view."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from schemas.pose import Person2D
from services.geometry import robust_depths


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
