"""One hand of one person in one frame -> the point on the table, or the reason there is none.

Pure: keypoints, the frame's own depth and intrinsics, and the workspace in; a result out.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from schemas.pose import Person2D
from services.geometry import (
    Intrinsics,
    RayStatus,
    deproject_keypoints,
    intersect_ray_plane,
)
from services.workspace.model import WorkspaceModel

FloatArray = NDArray[np.float64]


#: Points carried as data beside the shoulder->wrist ray when the layout has them: the elbow
#: (every layout), for rays that aim with the forearm; the index landmark (BlazePose's is the finger's first knuckle, not its tip: on the simulated
#: operator's pointing hand it sits a median 33 px from the rendered fingertip, against 3 px for
#: the wrist) and the eye on the hand's side, for rays that aim with them.
EXTRA_JOINTS = ("elbow", "index", "eye")


@dataclass(frozen=True, slots=True)
class HandHit:
    """`point` is set only when `reason == "ok"`; shoulder/wrist whenever they deprojected, and
    elbow/index_knuckle/eye (`{hand}_elbow`, `{hand}_index`, `{hand}_eye`) too when the person
    has them. The ray itself is shoulder->wrist whatever else is there."""

    hand: str
    reason: str
    point: FloatArray | None = None
    shoulder: FloatArray | None = None
    wrist: FloatArray | None = None
    elbow: FloatArray | None = None
    index_knuckle: FloatArray | None = None
    eye: FloatArray | None = None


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
) -> dict[str, HandHit]:
    """Shoulder->wrist ray of each hand against the table plane, inside the workspace polygon;
    the hand's index knuckle and eye are deprojected beside it when the layout has them.

    `joint_depth_m` ("shoulder", "wrist"): how far behind the visible surface the joint centre
    lies. Depth sees skin and cloth on the camera's side of a limb, so the surface points sit
    closer to the camera than the joints the person aims with, and by more at the thick shoulder
    than at the wrist: that tilts the ray. Each point is pushed back along its viewing ray.
    """
    joints = ("shoulder", "wrist", *EXTRA_JOINTS)
    names = [f"{h}_{j}" for h in hands for j in joints]
    uv = np.full((len(names), 2), np.nan)
    scores = np.zeros(len(names))
    for i, name in enumerate(names):
        kp = person.keypoints.get(name)
        if kp is not None:
            uv[i] = (kp.u, kp.v)
            scores[i] = kp.score
    points, valid = deproject_keypoints(intr, depth, depth_scale, uv, scores, min_score, window)
    if joint_depth_m:
        behind = np.array([joint_depth_m.get(n.rsplit("_", 1)[1], 0.0) for n in names])
        points = behind_surface(points, behind)
    out: dict[str, HandHit] = {}
    for k, hand in enumerate(hands):
        i_s, i_w, i_b, i_f, i_e = (len(joints) * k + j for j in range(5))
        shoulder = points[i_s] if valid[i_s] else None
        wrist = points[i_w] if valid[i_w] else None
        extra = {
            "elbow": points[i_b] if valid[i_b] else None,
            "index_knuckle": points[i_f] if valid[i_f] else None,
            "eye": points[i_e] if valid[i_e] else None,
        }
        if shoulder is None or wrist is None:
            missing = [j for j, idx in (("shoulder", i_s), ("wrist", i_w)) if not valid[idx]]
            kind = (
                "no_keypoint"
                if any(
                    f"{hand}_{j}" not in person.keypoints
                    or person.keypoints[f"{hand}_{j}"].score < min_score
                    for j in missing
                )
                else "no_depth"
            )
            reason = f"{kind}: {' and '.join(missing)}"
            out[hand] = HandHit(hand, reason, None, shoulder, wrist, **extra)
            continue
        hits = intersect_ray_plane(shoulder, wrist, workspace.plane)
        status = hits.reasons[0]
        if status is not RayStatus.OK:
            out[hand] = HandHit(hand, f"ray {status.value}", None, shoulder, wrist, **extra)
            continue
        point = hits.points[0]
        if not bool(workspace.contains(point)[0]):
            out[hand] = HandHit(hand, "outside workspace", None, shoulder, wrist, **extra)
            continue
        out[hand] = HandHit(hand, "ok", point, shoulder, wrist, **extra)
    return out
