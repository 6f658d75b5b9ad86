"""Rays a pose layout makes possible, measured on the accuracy protocol's own deixis frames.

Deixis casts `pointer.ray` (shoulder->wrist unless set); every layout gives the elbow and a
BlazePose layout also the index knuckle and the eye, so the same frames can say how each ray
model of `services.pointer.rays` (and two more through the eye) would have done: the sweep picks
the default with them (issue 13). Each ray is intersected, per frame and unsmoothed, with the table plane fitted to
the targets' truth points (they all lie on the table), and scored against the frame's truth.
`shoulder_wrist` is deixis's own ray recomputed: it should land within about a millimetre of
the published `raw_point` (the fitted plane against the calibrated one), a check on the method.
Every ray is scored on the same frames: those whose own shoulder->wrist hit deixis accepted (the
sample has a `raw_point`). A smoothed point stays valid through a few missed frames, and their
keypoints, which deixis refused, would otherwise count against one ray and not another.
Recomputed hits are not tested against the workspace polygon, unlike the published point.
The `_surface` rays are the same models through the joints as the camera saw them (the pointer's
push back, `pointer.joint_depth_m` along each viewing ray, undone), the `_centre` rays through the
joints pushed back to their anthropometric centres: one run says what the push back does on the
same frames.

Pure numpy, no I/O.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lab.evaluate.accuracy import ROLES, Gesture, RayPoints, Sample, SampleKey, Vec
from lab.evaluate.stats import summarize
from services.geometry import GeometryError, Plane, fit_plane, intersect_ray_plane
from services.pointer.rays import Ray, make_ray
from settings.pointer import ANTHROPOMETRIC_JOINT_DEPTH_M, JointDepth

#: Each ray by name: the `pointer.ray` model it is, or (origin, through) fields of RayPoints.
RAYS: dict[str, str | tuple[str, str]] = {
    "shoulder_wrist": "shoulder_wrist",
    "elbow_wrist": "elbow_wrist",
    "blend": "blend",
    "shoulder_index_knuckle": "shoulder_index",
    "eye_index_knuckle": "eye_index",
    "eye_wrist": ("eye", "wrist"),
    "shoulder_fingertip": "shoulder_fingertip",
    "eye_fingertip": "eye_fingertip",
    "sight_fingertip": "sight_fingertip",
    "shoulder_measured_fingertip": ("shoulder", "fingertip"),
    "shoulder_wrist_surface": "shoulder_wrist",
    "shoulder_fingertip_surface": "shoulder_fingertip",
    "shoulder_wrist_centre": "shoulder_wrist",
    "shoulder_fingertip_centre": "shoulder_fingertip",
}
#: Rays through re-placed joints: the push back the pointer applied undone (the surface the
#: camera saw), then `_centre` pushes them to the anthropometric joint centres.
JOINT_PLACEMENT: dict[str, Mapping[str, float]] = {
    "_surface": {},
    "_centre": ANTHROPOMETRIC_JOINT_DEPTH_M,
}


def _placement(name: str) -> Mapping[str, float] | None:
    for suffix, depth in JOINT_PLACEMENT.items():
        if name.endswith(suffix):
            return depth
    return None


def along_view(point: Vec | None, by_m: float) -> Vec | None:
    """A camera-frame point moved `by_m` along its own viewing ray (negative: toward the
    camera; locate.behind_surface for one point); None when that passes the camera."""
    if point is None:
        return None
    rng = float(np.linalg.norm(point))
    if rng + by_m <= 0.0:
        return None
    out: Vec = point * (1.0 + by_m / rng)
    return out


#: Points beyond shoulder and wrist: without any of them there is nothing new to measure.
EXTRA_POINTS = ("elbow", "index_knuckle", "eye", "eyes", "fingertip")


def ray_of(name: str, p: RayPoints, joint_depth_m: Mapping[str, float] | None = None) -> Ray | None:
    """Ray `name` (a key of RAYS) through one sample's points, None when it lacks them.
    `joint_depth_m`: the push back the pointer applied (default: its default), which the
    `_surface` and `_centre` rays replace with their own."""
    spec = RAYS[name]
    if isinstance(spec, tuple):
        o, t = getattr(p, spec[0]), getattr(p, spec[1])
        return None if o is None or t is None else Ray(o, t)
    joints = {
        "shoulder": p.shoulder,
        "elbow": p.elbow,
        "wrist": p.wrist,
        "index": p.index_knuckle,
        "eye": p.eye,
        "eyes": p.eyes,
        "fingertip": p.fingertip,
    }
    wanted = _placement(name)
    if wanted is not None:
        applied = JointDepth().as_map() if joint_depth_m is None else joint_depth_m
        joints = {
            j: along_view(v, wanted.get(j, 0.0) - applied.get(j, 0.0)) for j, v in joints.items()
        }
    ray = make_ray(spec, joints)
    return ray if isinstance(ray, Ray) else None


def target_truths(
    gestures: Sequence[Gesture], samples: Mapping[SampleKey, Sequence[Sample]]
) -> list[Vec]:
    """One truth point per target (camera frame): the mean over its samples of every mode."""
    by_index = {g.index: g for g in gestures}
    per_target: defaultdict[str, list[Vec]] = defaultdict(list)
    for (_, index), got in samples.items():
        g = by_index.get(index)
        if g is not None:
            per_target[g.target].extend(s.truth_camera for s in got)
    return [np.mean(np.stack(v), axis=0) for v in per_target.values() if v]


def table_plane(truths: Sequence[Vec]) -> Plane:
    """Least-squares plane through the targets' truths; GeometryError under 3 or collinear."""
    return fit_plane(np.stack(truths) if truths else np.zeros((0, 3)))


def _stats(errors: Sequence[float]) -> dict[str, Any]:
    st = summarize(errors)
    return {
        "samples": st.samples,
        "mean_error_m": st.mean_m,
        "median_error_m": st.median_m,
        "p95_error_m": st.p95_m,
    }


def ray_hits(
    points: Sequence[RayPoints],
    plane: Plane,
    name: str,
    joint_depth_m: Mapping[str, float] | None = None,
) -> tuple[list[int], np.ndarray]:
    """(indices into `points` that have the ray's points and hit forward, their hits (k, 3))."""
    rays = [ray_of(name, p, joint_depth_m) for p in points]
    have = [i for i, r in enumerate(rays) if r is not None]
    if not have:
        return [], np.zeros((0, 3))
    hits = intersect_ray_plane(
        np.stack([r.origin for r in rays if r is not None]),
        np.stack([r.through for r in rays if r is not None]),
        plane,
    )
    keep = [i for i, ok in zip(have, hits.valid, strict=True) if ok]
    return keep, hits.points[hits.valid]


def role_rays(
    samples: Sequence[Sample], plane: Plane, joint_depth_m: Mapping[str, float] | None = None
) -> dict[str, Any]:
    """`{samples, raw, <ray>: {with_points, samples, mean/median/p95_error_m}}` for one hand.

    `with_points`: samples that had the ray's two points; `samples`: those whose ray hit the
    plane forward of its origin (the ones scored); `max_from_raw_m`: the largest gap to the
    published raw point, about 0 for the ray the run cast, which checks the recomputation.
    """
    kept = [s for s in samples if s.rays is not None and s.rays.raw_point is not None]
    points = [s.rays for s in kept if s.rays is not None]
    raw = [
        float(np.linalg.norm(p.raw_point - s.truth_camera))
        for s, p in zip(kept, points, strict=True)
        if p.raw_point is not None
    ]
    out: dict[str, Any] = {"samples": len(kept), "raw": _stats(raw)}
    for name in RAYS:
        idx, hits = ray_hits(points, plane, name, joint_depth_m)
        errors = [
            float(np.linalg.norm(h - kept[i].truth_camera)) for i, h in zip(idx, hits, strict=True)
        ]
        with_points = sum(1 for p in points if ray_of(name, p, joint_depth_m) is not None)
        gaps = [
            float(np.linalg.norm(h - rp))
            for i, h in zip(idx, hits, strict=True)
            if (rp := points[i].raw_point) is not None
        ]
        out[name] = {
            "with_points": with_points,
            **_stats(errors),
            "max_from_raw_m": max(gaps) if gaps else None,
        }
    return out


def rays_summary(
    gestures: Sequence[Gesture],
    samples: Mapping[SampleKey, Sequence[Sample]],
    mode: str = "deixis",
    joint_depth_m: Mapping[str, float] | None = None,
) -> dict[str, Any] | None:
    """The summary's `rays`: the fitted plane, then per hand role each ray's errors.

    None when no sample of `mode` has an elbow, an index knuckle or an eye (nothing beyond
    deixis's own ray to measure); `{"plane": None, "note": ...}` when the targets do not span a plane.
    """
    by_role: dict[str, list[Sample]] = {}
    for role in ROLES:
        mine = [g.index for g in gestures if g.role == role]
        if mine:
            by_role[role] = [s for i in mine for s in samples.get((mode, i), ())]
    extra = any(
        s.rays is not None and any(getattr(s.rays, f) is not None for f in EXTRA_POINTS)
        for got in by_role.values()
        for s in got
    )
    if not extra:
        return None
    truths = target_truths(gestures, samples)
    try:
        plane = table_plane(truths)
    except GeometryError as exc:
        return {"plane": None, "note": f"no table plane from {len(truths)} targets: {exc}"}
    out: dict[str, Any] = {
        "plane": {
            "normal": [float(x) for x in plane.normal],
            "d": plane.d,
            "residual_m": plane.residual_m,
            "targets": len(truths),
        }
    }
    for name, got in by_role.items():
        out[name] = role_rays(got, plane, joint_depth_m)
    return out


def _cm(value: float | None) -> str:
    return "-" if value is None else f"{value * 100:.2f}"


def rays_markdown(rays: Mapping[str, Any]) -> list[str]:
    """results.md's section: per hand, each ray's n, mean, median and p95 (cm)."""
    from lab.evaluate.report import md_table

    lines = [
        "## Rays through other landmarks (deixis frames, unsmoothed)",
        "",
        "Each ray intersected per frame with the table plane fitted to the targets' truths; "
        "`raw` is deixis's published unsmoothed point. n: samples scored / samples with the "
        "ray's points.",
        "",
    ]
    if rays.get("plane") is None:
        return [*lines, str(rays.get("note", "no table plane")), ""]
    rows: list[list[object]] = []
    for role in ROLES:
        st = rays.get(role)
        if st is None:
            continue
        raw = st["raw"]
        rows.append(
            [
                role,
                "raw",
                f"{raw['samples']}/{st['samples']}",
                _cm(raw["mean_error_m"]),
                _cm(raw["median_error_m"]),
                _cm(raw["p95_error_m"]),
            ]
        )
        for name in RAYS:
            r = st[name]
            rows.append(
                [
                    role,
                    name,
                    f"{r['samples']}/{r['with_points']}",
                    _cm(r["mean_error_m"]),
                    _cm(r["median_error_m"]),
                    _cm(r["p95_error_m"]),
                ]
            )
    return [*lines, md_table(["hand", "ray", "n", "mean", "median", "p95"], rows), ""]
