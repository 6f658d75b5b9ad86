"""Pointing rays: which two body points a pointing line runs through (`pointer.ray`).

The published tool casts shoulder->wrist. With a bent elbow that line leaves the forearm's
direction, and people aim with the forearm and finger, so deixis can cast others:
- `shoulder_wrist`: the reference's line;
- `elbow_wrist`: the forearm;
- `shoulder_index` / `eye_index`: through the index landmark (BlazePose's is the knuckle);
- `blend`: from the wrist, along a direction that turns from shoulder->wrist toward the forearm
  as the elbow bends (weight bend / `full_bend_deg`, capped at 1): straight arms keep the long,
  steady shoulder baseline, bent ones follow the forearm;
- `shoulder_fingertip` / `eye_fingertip`: through the fingertip, estimated by carrying the
  forearm's line on past the wrist by a hand's length (`HAND_PER_FOREARM` of the measured
  forearm: the pointing finger continues the forearm, and no layout here has a fingertip; the
  BlazePose index landmark is the knuckle). Eye->fingertip is the line people sight along
  (Mayer et al., CHI 2015; Henriques et al. 2014), shoulder->fingertip the reference's line moved
  to the finger.
- `sight_fingertip`: from a point `SIGHT_EYE_WEIGHT` of the way from the shoulder to the eyes'
  midpoint, through the fingertip the depth image shows (services/pointer/fingertip.py): the
  sighting line of people who put the fingertip between eye and target (Herbort & Kunde
  2016, 2018) without sighting along it exactly. The midpoint, not one eye, since which eye
  dominates is not known (it is the hand's side for about 70 % of people).

Pure numpy: camera-frame points in, (origin, through) out, or the names of what is missing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import get_args

import numpy as np
from numpy.typing import NDArray

from schemas.pointer import RayModel

FloatArray = NDArray[np.float64]

RAY_MODELS: tuple[RayModel, ...] = get_args(RayModel)
#: The elbow bend at which `blend` follows the forearm alone (degrees); fixed a priori, not fitted.
FULL_BEND_DEG = 30.0

#: Wrist to index tip over elbow to wrist: 0.108 H / 0.146 H (Drillis & Contini), a ratio of
#: the person's own segments, so no height is needed.
HAND_PER_FOREARM = 0.108 / 0.146

#: `sight_fingertip`'s origin: this share of the way from the shoulder to the eyes' midpoint.
#: Chosen on the tuning sweep (seed 101, 12 scenarios, BlazePose): 0.2-0.28 are within 0.05 cm
#: of each other there, 0 (shoulder->fingertip) misses by 1.4 cm more and 0.5 by 1.7 cm more.
#: The simulated operator aims from 0.28 of the way to its sighting eye, a value fitted to the
#: paper's error (services/camera/README.md), so on the simulation this recovers its own
#: parameter; a person's own weight is theirs, which the online correction learns around.
SIGHT_EYE_WEIGHT = 0.25

#: Each plain ray by name: (origin joint, through joint).
LINES: dict[str, tuple[str, str]] = {
    "shoulder_wrist": ("shoulder", "wrist"),
    "elbow_wrist": ("elbow", "wrist"),
    "shoulder_index": ("shoulder", "index"),
    "eye_index": ("eye", "index"),
}
#: The joints each model needs.
NEEDS: dict[str, tuple[str, ...]] = {
    **LINES,
    "blend": ("shoulder", "elbow", "wrist"),
    "shoulder_fingertip": ("shoulder", "elbow", "wrist"),
    "eye_fingertip": ("eye", "elbow", "wrist"),
    "sight_fingertip": ("shoulder", "eyes", "fingertip"),
}
#: The fingertip rays: their origin joint.
FINGERTIP_ORIGIN = {"shoulder_fingertip": "shoulder", "eye_fingertip": "eye"}


def fingertip(elbow: FloatArray, wrist: FloatArray) -> FloatArray:
    """The index fingertip of a pointing hand: the forearm's line carried past the wrist."""
    out: FloatArray = wrist + HAND_PER_FOREARM * (wrist - elbow)
    return out


@dataclass(frozen=True, slots=True)
class Ray:
    """A line from `origin` through `through` (camera frame, metres)."""

    origin: FloatArray
    through: FloatArray


def elbow_bend_deg(shoulder: FloatArray, elbow: FloatArray, wrist: FloatArray) -> float:
    """Angle between the upper arm and the forearm: 0 for a straight arm (NaN if degenerate)."""
    upper = elbow - shoulder
    fore = wrist - elbow
    nu, nf = float(np.linalg.norm(upper)), float(np.linalg.norm(fore))
    if nu < 1e-6 or nf < 1e-6:
        return math.nan
    c = float(np.dot(upper, fore)) / (nu * nf)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def blend_weight(bend_deg: float, full_bend_deg: float = FULL_BEND_DEG) -> float:
    """How much `blend` follows the forearm: 0 straight, 1 at or beyond `full_bend_deg`."""
    if not math.isfinite(bend_deg):
        return 0.0
    return min(1.0, max(0.0, bend_deg / full_bend_deg))


def make_ray(
    model: str,
    joints: Mapping[str, FloatArray | None],
    full_bend_deg: float = FULL_BEND_DEG,
) -> Ray | list[str]:
    """The model's ray from `joints` ("shoulder", "elbow", "wrist", "index", "eye", "eyes",
    "fingertip"), or the names of the joints it needs and does not have."""
    need = NEEDS.get(model)
    if need is None:
        raise ValueError(f"unknown ray model {model!r}: one of {', '.join(NEEDS)}")
    missing = [j for j in need if joints.get(j) is None]
    if missing:
        return missing
    if model in LINES:
        origin, through = LINES[model]
        o, t = joints[origin], joints[through]
        assert o is not None and t is not None
        return Ray(o, t)
    if model in FINGERTIP_ORIGIN:
        o, e, w = joints[FINGERTIP_ORIGIN[model]], joints["elbow"], joints["wrist"]
        assert o is not None and e is not None and w is not None
        return Ray(o, fingertip(e, w))
    if model == "sight_fingertip":
        s, eyes, tip = joints["shoulder"], joints["eyes"], joints["fingertip"]
        assert s is not None and eyes is not None and tip is not None
        return Ray(sight_origin(s, eyes), tip)
    s, e, w = joints["shoulder"], joints["elbow"], joints["wrist"]
    assert s is not None and e is not None and w is not None
    k = blend_weight(elbow_bend_deg(s, e, w), full_bend_deg)
    d_long = _unit(w - s)
    d_fore = _unit(w - e)
    if d_long is None or d_fore is None:
        return Ray(s, w)
    d = (1.0 - k) * d_long + k * d_fore
    n = float(np.linalg.norm(d))
    if n < 1e-9:
        return Ray(s, w)
    return Ray(w - d / n, w)  # a point one metre behind the wrist: the ray starts at the wrist


def sight_origin(shoulder: FloatArray, eyes: FloatArray) -> FloatArray:
    """Where `sight_fingertip` starts: `SIGHT_EYE_WEIGHT` from the shoulder toward the eyes
    (points (3,) or rows (N, 3))."""
    out: FloatArray = shoulder + SIGHT_EYE_WEIGHT * (eyes - shoulder)
    return out


def _unit(v: FloatArray) -> FloatArray | None:
    n = float(np.linalg.norm(v))
    return None if n < 1e-9 else v / n
