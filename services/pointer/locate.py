"""One hand of one person in one frame -> the point on the table, or the reason there is none.

Pure: keypoints, the frame's own depth and intrinsics, and the workspace in; a result out.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial

import numpy as np
from numpy.typing import NDArray

from schemas.pose import Person2D
from services.geometry import (
    Intrinsics,
    RayStatus,
    deproject_keypoints,
    intersect_ray_plane,
)
from services.pointer.fingertip import find_fingertip
from services.pointer.rays import HAND_PER_FOREARM, NEEDS, Ray, make_ray
from services.workspace.model import WorkspaceModel

FloatArray = NDArray[np.float64]


#: Points carried as data beside the shoulder->wrist ray when the layout has them: the elbow
#: (every layout), for rays that aim with the forearm; the index landmark (BlazePose's is the finger's first knuckle, not its tip: on the simulated
#: operator's pointing hand it sits a median 33 px from the rendered fingertip, against 3 px for
#: the wrist) and the eye on the hand's side, for rays that aim with them.
EXTRA_JOINTS = ("elbow", "index", "eye")
#: The forearm length (m) the fingertip search scales its reach by is clipped to this range, so
#: an elbow deprojected onto the wall behind cannot send the search across the table.
FOREARM_RANGE_M = (0.15, 0.35)


@dataclass(frozen=True, slots=True)
class Observation:
    """What one joint's point was made from: its keypoint (px), score and the depth seen there
    (the surface, metres, before the push back); the uncertainty is propagated from these."""

    u: float
    v: float
    score: float
    z: float


@dataclass(frozen=True, slots=True)
class HandHit:
    """`point` is set only when `reason == "ok"`; shoulder/wrist whenever they deprojected, and
    elbow/index_knuckle/eye (`{hand}_elbow`, `{hand}_index`, `{hand}_eye`) too when the person
    has them, `eyes` (both eyes' midpoint) when the person has both, and `fingertip` when the
    depth image shows one beyond the wrist (services/pointer/fingertip.py), whatever the ray,
    so that other rays can be compared on the same frames (`eyes` and `fingertip` only when
    the ray needs them or every ray is measured, see `locate_hands`). `ray` is the model the point was cast along; `observed` holds what each joint
    that deprojected was made from ("shoulder", "elbow", "wrist", "index", "eye")."""

    hand: str
    reason: str
    point: FloatArray | None = None
    shoulder: FloatArray | None = None
    wrist: FloatArray | None = None
    elbow: FloatArray | None = None
    index_knuckle: FloatArray | None = None
    eye: FloatArray | None = None
    eyes: FloatArray | None = None
    fingertip: FloatArray | None = None
    ray: str = "shoulder_wrist"
    observed: Mapping[str, Observation] = field(default_factory=dict)


def _hand_hit(
    hand: str,
    got: Mapping[str, FloatArray | None],
    ray: str,
    observed: Mapping[str, Observation],
    reason: str,
    point: FloatArray | None = None,
) -> HandHit:
    return HandHit(
        hand,
        reason,
        point,
        got["shoulder"],
        got["wrist"],
        got["elbow"],
        got["index"],
        got["eye"],
        got.get("eyes"),
        got.get("fingertip"),
        ray,
        observed,
    )


def behind_surface(points: FloatArray, depth_m: NDArray[np.float64]) -> FloatArray:
    """Each camera-frame point moved `depth_m` further along its own viewing ray (NaN kept)."""
    rng = np.linalg.norm(points, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        moved: FloatArray = points * (1.0 + depth_m[:, None] / rng)
    return moved


def locate_hands(
    person: Person2D,
    hands: list[str],
    depth: NDArray[np.uint16],
    depth_scale: float,
    intr: Intrinsics,
    workspace: WorkspaceModel,
    min_score: float,
    window: int,
    joint_depth_m: Mapping[str, float] | None = None,
    ray: str = "shoulder_wrist",
    max_below_m: float | None = None,
    measure_every_ray: bool = False,
) -> dict[str, HandHit]:
    """The `ray` model (services/pointer/rays.py) of each hand against the table plane, inside
    the workspace polygon; every joint of the layout is deprojected and carried as data.

    A hand without one of the ray's joints has no point (reason `no_keypoint: elbow` or
    `no_depth: elbow`): no other ray stands in. With `max_below_m`, a ray whose far joint (the
    wrist, or the index knuckle) lies more than that below the table is refused.

    `joint_depth_m` ("shoulder", "elbow", "wrist"): how far behind the visible surface the
    joint centre lies. Depth sees skin and cloth on the camera's side of a limb, so the surface
    points sit closer to the camera than the joints the person aims with, and by more at the
    thick shoulder than at the wrist: that tilts the ray. Each point is pushed back along its
    viewing ray.

    The eyes' midpoint and the fingertip are measured only when `ray` runs through them, or
    with `measure_every_ray`, so that other rays can be scored on the same frames: the
    fingertip search costs milliseconds a frame that a ray without it need not pay.
    """
    joints = ("shoulder", "wrist", *EXTRA_JOINTS)
    names = [f"{h}_{j}" for h in hands for j in joints]
    uv, scores = pixels_and_scores(person, names)
    points, valid = deproject_keypoints(intr, depth, depth_scale, uv, scores, min_score, window)
    surface = points.copy()
    surface_z = points[:, 2].copy()
    if joint_depth_m:
        behind = np.array([joint_depth_m.get(n.rsplit("_", 1)[1], 0.0) for n in names])
        points = behind_surface(points, behind)
    out: dict[str, HandHit] = {}
    need = NEEDS.get(ray, ())
    want_eyes = measure_every_ray or "eyes" in need
    want_tip = measure_every_ray or "fingertip" in need
    eyes = _eyes(person, intr, depth, depth_scale, min_score, window) if want_eyes else None
    for k, hand in enumerate(hands):
        at = {j: len(joints) * k + i for i, j in enumerate(joints)}
        got = {j: (points[i] if valid[i] else None) for j, i in at.items()}
        observed = {
            j: Observation(float(uv[i, 0]), float(uv[i, 1]), float(scores[i]), float(surface_z[i]))
            for j, i in at.items()
            if valid[i]
        }
        got["eyes"] = None if eyes is None else eyes[0]
        if eyes is not None:
            observed["eyes"] = eyes[1]
        tip = None
        if want_tip and valid[at["wrist"]] and valid[at["elbow"]]:
            wrist, elbow = surface[at["wrist"]], surface[at["elbow"]]
            fore = wrist - elbow
            hand_length = HAND_PER_FOREARM * float(np.clip(np.linalg.norm(fore), *FOREARM_RANGE_M))
            tip = find_fingertip(
                depth, depth_scale, intr, workspace.plane, wrist, fore, hand_length
            )
        got["fingertip"] = None if tip is None else tip.point
        if tip is not None:
            observed["fingertip"] = Observation(tip.u, tip.v, 1.0, tip.z)

        hit = partial(_hand_hit, hand, got, ray, observed)
        made = make_ray(ray, got)
        if not isinstance(made, Ray):
            out[hand] = hit(_missing_reason(person, hand, made, min_score))
            continue
        hits = intersect_ray_plane(made.origin, made.through, workspace.plane)
        status = hits.reasons[0]
        if status is not RayStatus.OK:
            out[hand] = hit(f"ray {status.value}")
            continue
        if max_below_m is not None:
            below = -float(workspace.plane.signed_distance(made.through)[0])
            if below > max_below_m:
                far = (
                    "index knuckle"
                    if ray.endswith("_index")
                    else "fingertip"
                    if "fingertip" in need
                    else "wrist"
                )
                out[hand] = hit(f"{far} below table")
                continue
        point = hits.points[0]
        if not bool(workspace.contains(point)[0]):
            out[hand] = hit("outside workspace")
            continue
        out[hand] = hit("ok", point)
    return out


def pixels_and_scores(
    person: Person2D, names: Sequence[str]
) -> tuple[FloatArray, NDArray[np.float64]]:
    """The named keypoints' pixels (NaN where absent) and scores (0 where absent), in order,
    as `deproject_keypoints` takes them."""
    uv = np.full((len(names), 2), np.nan)
    scores = np.zeros(len(names))
    for i, name in enumerate(names):
        kp = person.keypoints.get(name)
        if kp is not None:
            uv[i] = (kp.u, kp.v)
            scores[i] = kp.score
    return uv, scores


def _missing_reason(person: Person2D, hand: str, missing: list[str], min_score: float) -> str:
    """Why a ray's joints are missing: a keypoint the model did not give (or gave below
    `min_score`; "eyes" needs both), else a hole in the depth there; the fingertip last, as it
    is looked for only beyond a wrist and elbow that were found."""

    def named(joint: str) -> list[str]:
        return ["left_eye", "right_eye"] if joint == "eyes" else [f"{hand}_{joint}"]

    joints = [j for j in missing if j != "fingertip"]
    if not joints:
        return "no_fingertip: none in the depth image beyond the wrist"
    unseen = any(
        name not in person.keypoints or person.keypoints[name].score < min_score
        for j in joints
        for name in named(j)
    )
    return f"{'no_keypoint' if unseen else 'no_depth'}: {' and '.join(joints)}"


def _eyes(
    person: Person2D,
    intr: Intrinsics,
    depth: NDArray[np.uint16],
    depth_scale: float,
    min_score: float,
    window: int,
) -> tuple[FloatArray, Observation] | None:
    """Both eyes' midpoint, the joint "eyes" (None unless both deprojected), and its observation,
    is the mean of theirs, which deprojects to the midpoint up to the eyes' depth difference."""
    uv, scores = pixels_and_scores(person, ("left_eye", "right_eye"))
    points, valid = deproject_keypoints(intr, depth, depth_scale, uv, scores, min_score, window)
    if not bool(valid.all()):
        return None
    u, v = uv.mean(axis=0)
    seen = Observation(float(u), float(v), float(scores.min()), float(points[:, 2].mean()))
    return points.mean(axis=0), seen
