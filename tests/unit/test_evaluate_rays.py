"""The rays a layout makes possible, on synthetic geometry whose every hit is known.

The table is tilted in the camera frame. In the table's own frame (u, v along it, h above it)
the shoulder and the eye sit at h = 0.4 and the wrist and the knuckle at h = 0.2, each halfway
from the shoulder to the hit it was built for: a ray from height 0.4 through height 0.2 lands
at 2 * through - origin, so shoulder->wrist lands on H_sw, shoulder->knuckle on H_sk, and with
the eye offset by D from the shoulder, eye->knuckle on H_sk - D and eye->wrist on H_sw - D.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lab.evaluate.accuracy import (
    Gesture,
    RayPoints,
    Sample,
    SampleKey,
    SimSampler,
    markdown,
    sample_of,
)
from lab.evaluate.accuracy_cmd import REPORT_MODES, Options, Outcome, summary_of
from lab.evaluate.rays import ray_of, rays_summary, table_plane, target_truths
from schemas.base import WORKPLANE_FRAME, Point3
from schemas.pointer import PointedPoint
from schemas.sim import SimTruth
from services.pointer.locate import behind_surface
from settings import load_settings

# The table frame in the camera frame: origin, two axes along the table, and its normal.
ORIGIN = np.array([0.0, 0.3, 1.5])
E_U = np.array([1.0, 0.0, 0.0])
E_V = np.array([0.0, 0.8, -0.6])
NORMAL = np.cross(E_U, E_V)  # (0, 0.6, 0.8)
TARGETS = {"T1": (0.0, 0.0), "T2": (0.3, 0.0), "T3": (0.0, 0.2), "T4": (0.3, 0.2)}
SHOULDER = np.array([-0.2, -0.5, 0.4])  # offset from the target, table frame
EYE_FROM_SHOULDER = np.array([0.05, 0.0, 0.0])
OFF_SW = np.array([0.01, 0.0, 0.0])  # shoulder->wrist lands 1 cm off
OFF_SK = np.array([0.0, 0.03, 0.0])  # shoulder->knuckle lands 3 cm off
OFF_EW = np.array([-0.02, 0.0, 0.0])  # elbow->wrist lands 2 cm off
# eye->knuckle lands OFF_SK - EYE_FROM_SHOULDER (5.83 cm), eye->wrist OFF_SW - it (4 cm)
EXPECTED = {
    "shoulder_wrist": 0.01,
    "shoulder_index_knuckle": 0.03,
    "eye_index_knuckle": float(np.hypot(0.05, 0.03)),
    "eye_wrist": 0.04,
    "elbow_wrist": 0.02,
}


def cam(table: np.ndarray) -> np.ndarray:
    """A table-frame point (u, v, h) in the camera frame."""
    out: np.ndarray = ORIGIN + table[0] * E_U + table[1] * E_V + table[2] * NORMAL
    return out


def target(name: str) -> np.ndarray:
    u, v = TARGETS[name]
    return np.array([u, v, 0.0])


def geometry(name: str, scale: float = 1.0) -> RayPoints:
    """A sample's points for target `name`; every ray's miss scaled by `scale`."""
    t = target(name)
    shoulder = t + SHOULDER
    h_sw = t + scale * OFF_SW
    h_sk = t + scale * OFF_SK
    wrist = (shoulder + h_sw) / 2
    h_ew = t + scale * OFF_EW
    return RayPoints(
        raw_point=cam(h_sw),
        shoulder=cam(shoulder),
        wrist=cam(wrist),
        index_knuckle=cam((shoulder + h_sk) / 2),
        eye=cam(shoulder + scale * EYE_FROM_SHOULDER),
        # at h = 0.3 on the line from elbow->wrist's hit through the wrist (h = 0.2)
        elbow=cam(wrist + (wrist - h_ew) / 2),
    )


def sample(seq: int, name: str, rays: RayPoints | None) -> Sample:
    truth = cam(target(name))
    point = rays.raw_point if rays is not None and rays.raw_point is not None else truth
    return Sample(seq, point, truth, None, None, rays)


def protocol(
    scales: tuple[float, ...] = (1.0, 2.0),
) -> tuple[list[Gesture], dict[SampleKey, list[Sample]]]:
    """Both hands over the four targets; each gesture's samples at the given scales."""
    gestures = [Gesture(i, n, "dominant", "right") for i, n in enumerate(TARGETS)]
    gestures += [Gesture(4 + i, n, "non_dominant", "left") for i, n in enumerate(TARGETS)]
    samples: dict[SampleKey, list[Sample]] = {}
    for g in gestures:
        factor = 1.0 if g.role == "dominant" else 3.0
        samples[("deixis", g.index)] = [
            sample(k, g.target, geometry(g.target, factor * s)) for k, s in enumerate(scales)
        ]
        samples[("reference", g.index)] = [sample(0, g.target, None)]
    return gestures, samples


def test_every_ray_lands_where_it_was_built_to() -> None:
    gestures, samples = protocol()
    rays = rays_summary(gestures, samples)
    assert rays is not None
    plane = rays["plane"]
    assert plane["targets"] == 4 and plane["residual_m"] == pytest.approx(0.0, abs=1e-12)
    assert abs(float(np.dot(plane["normal"], NORMAL))) == pytest.approx(1.0)
    for role, factor in (("dominant", 1.0), ("non_dominant", 3.0)):
        st = rays[role]
        assert st["samples"] == 8
        # four samples at 1x the built miss, four at 2x: mean and median 1.5x, p95 2x
        assert st["raw"]["mean_error_m"] == pytest.approx(1.5 * factor * 0.01)
        for name, miss in EXPECTED.items():
            r = st[name]
            assert (r["samples"], r["with_points"]) == (8, 8), name
            assert r["mean_error_m"] == pytest.approx(1.5 * factor * miss), name
            assert r["median_error_m"] == pytest.approx(1.5 * factor * miss), name
            assert r["p95_error_m"] == pytest.approx(2.0 * factor * miss), name
        # the raw points were cast along shoulder->wrist: that ray meets them, another does not
        assert st["shoulder_wrist"]["max_from_raw_m"] == pytest.approx(0.0, abs=1e-9)
        assert st["eye_wrist"]["max_from_raw_m"] > 0.01 * factor
        # blend's ray leaves the wrist between the two arm lines: its hit lies between theirs
        assert st["blend"]["samples"] == 8
        worst = max(st["shoulder_wrist"]["mean_error_m"], st["elbow_wrist"]["mean_error_m"])
        assert st["blend"]["mean_error_m"] <= worst + 1e-9


def test_samples_without_the_points_are_not_counted() -> None:
    gestures, samples = protocol(scales=(1.0,))
    dom = samples[("deixis", 0)][0]
    assert dom.rays is not None
    g = dom.rays
    samples[("deixis", 0)] = [sample(0, "T1", RayPoints(None, g.shoulder, g.wrist, None, g.eye))]
    t2 = geometry("T2")
    samples[("deixis", 1)] = [sample(0, "T2", RayPoints(t2.raw_point, t2.shoulder, t2.wrist))]
    samples[("deixis", 2)].append(sample(1, "T3", None))  # a sample without geometry at all
    rays = rays_summary(gestures, samples)
    assert rays is not None
    st = rays["dominant"]
    # Left out: the one without geometry, and the one whose own hit deixis refused (no raw
    # point: its smoothed point was held through the miss), so every ray is scored on one set.
    assert st["samples"] == 3
    assert st["raw"]["samples"] == 3
    assert (st["shoulder_wrist"]["samples"], st["shoulder_wrist"]["with_points"]) == (3, 3)
    assert st["shoulder_index_knuckle"]["with_points"] == 2
    assert st["eye_index_knuckle"]["with_points"] == 2
    assert st["eye_wrist"]["with_points"] == 2
    assert st["eye_index_knuckle"]["mean_error_m"] == pytest.approx(EXPECTED["eye_index_knuckle"])
    assert rays["non_dominant"]["eye_wrist"]["with_points"] == 4


def test_a_ray_that_points_away_from_the_table_is_not_scored() -> None:
    gestures, samples = protocol(scales=(1.0,))
    t = target("T1")
    shoulder = t + SHOULDER
    # wrist and knuckle above the shoulder: both rays meet the table's plane behind it
    above = [cam(shoulder + np.array([0.0, 0.0, h])) for h in (0.1, 0.2)]
    up = RayPoints(cam(t), cam(shoulder), above[0], above[1], None)
    samples[("deixis", 0)] = [sample(0, "T1", up)]
    st = rays_summary(gestures, samples)
    assert st is not None
    sw = st["dominant"]["shoulder_wrist"]
    assert (sw["samples"], sw["with_points"]) == (3, 4)
    sk = st["dominant"]["shoulder_index_knuckle"]
    assert (sk["samples"], sk["with_points"]) == (3, 4)
    assert sk["mean_error_m"] == pytest.approx(0.03)


def test_the_plane_is_fitted_to_the_targets_truths() -> None:
    gestures, samples = protocol()
    truths = target_truths(gestures, samples)
    assert len(truths) == 4
    plane = table_plane(truths)
    assert plane.signed_distance(np.stack([cam(target(n)) for n in TARGETS])) == pytest.approx(
        np.zeros(4), abs=1e-12
    )
    assert abs(float(plane.normal @ NORMAL)) == pytest.approx(1.0)
    # a point 10 cm above the table is 10 cm from the fitted plane
    assert abs(plane.signed_distance(cam(np.array([0.1, 0.1, 0.1])))[0]) == pytest.approx(0.1)
    noisy = [p + np.array([0.0, 0.0, 0.002 * (-1) ** i]) for i, p in enumerate(truths)]
    assert table_plane(noisy).residual_m > 0.0


def test_targets_on_a_line_give_no_plane_but_say_why() -> None:
    gestures, samples = protocol()
    keep = {g.index for g in gestures if g.target in ("T1", "T2")}
    only = {k: v for k, v in samples.items() if k[1] in keep}
    rays = rays_summary(gestures, only)
    assert rays is not None and rays["plane"] is None
    assert "2 targets" in rays["note"]


def test_a_layout_without_knuckle_or_eye_gives_no_rays() -> None:
    gestures, samples = protocol()
    for key, got in samples.items():
        samples[key] = [
            sample(s.frame_seq, gestures[key[1]].target, None)
            if s.rays is None
            else Sample(
                s.frame_seq,
                s.point_camera,
                s.truth_camera,
                None,
                None,
                RayPoints(s.rays.raw_point, s.rays.shoulder, s.rays.wrist),
            )
            for s in got
        ]
    assert rays_summary(gestures, samples) is None
    assert rays_summary(gestures, protocol()[1], mode="reference") is None


def _pointed(seq: int, mode: str, rays: RayPoints) -> PointedPoint:
    def p3(v: np.ndarray | None) -> Point3 | None:
        return None if v is None else Point3.of("camera:cam0", tuple(v))

    assert rays.raw_point is not None
    return PointedPoint(
        camera_id="cam0",
        hand="right",
        valid=True,
        point=p3(rays.raw_point),
        point_workplane=Point3.of(WORKPLANE_FRAME, (0.1, 0.1, 0.0)),
        raw_point=p3(rays.raw_point),
        shoulder=p3(rays.shoulder),
        wrist=p3(rays.wrist),
        index_knuckle=p3(rays.index_knuckle),
        eye=p3(rays.eye),
        frame_seq=seq,
        frame_stamp=float(seq),
        stamp=float(seq),
        mode=mode,
    )


def test_a_deixis_sample_keeps_its_pointed_geometry() -> None:
    g = geometry("T1")
    truth = cam(target("T1"))
    kept = sample_of(_pointed(3, "deixis", g), truth, None)
    assert kept.rays is not None
    for field in ("raw_point", "shoulder", "wrist", "index_knuckle", "eye"):
        assert getattr(kept.rays, field) == pytest.approx(getattr(g, field)), field
    assert sample_of(_pointed(3, "reference", g), truth, None).rays is None
    bare = _pointed(4, "deixis", RayPoints(g.raw_point, g.shoulder, g.wrist))
    got = sample_of(bare, truth, None).rays
    assert got is not None and got.index_knuckle is None and got.eye is None
    assert got.wrist == pytest.approx(g.wrist)


def test_the_accuracy_summary_carries_rays_from_the_sampled_points(tmp_path: Path) -> None:
    gestures = [Gesture(i, n, "dominant", "right") for i, n in enumerate(TARGETS)]
    sampler = SimSampler(gestures, 2, REPORT_MODES)
    seq = 0
    for g in gestures:
        for scale in (1.0, 2.0):
            sampler.add_truth(
                SimTruth(
                    camera_id="cam0",
                    frame_seq=seq,
                    stamp=float(seq),
                    joints={},
                    keypoints={},
                    hand="right",
                    phase="holding",
                    gesture_index=g.index,
                    aimed_target=g.target,
                    aimed_point=Point3.of("camera:cam0", tuple(cam(target(g.target)))),
                    aimed_point_workplane=Point3.of(WORKPLANE_FRAME, (0.1, 0.1, 0.0)),
                )
            )
            geo = geometry(g.target, scale)
            sampler.add_point(_pointed(seq, "deixis", geo))
            sampler.add_point(_pointed(seq, "reference", geo))
            seq += 1
    assert sampler.complete()
    settings = load_settings(None, [], environ={})
    opts = Options("sim", 2, list(TARGETS), ["dominant"], "right", 60.0, None)
    summary = summary_of(opts, Outcome(gestures, sampler.samples(), settings, True), 1.0)
    rays = json.loads(json.dumps(summary["rays"]))
    assert set(rays) == {"plane", "dominant"}
    sw = rays["dominant"]["eye_wrist"]
    assert sw["samples"] == 8 and sw["mean_error_m"] == pytest.approx(1.5 * 0.04)
    assert summary["deixis"]["dominant"]["samples"] == 8  # the existing contract is intact
    text = markdown(summary, REPORT_MODES)
    assert "## Rays through other landmarks" in text
    assert "| dominant | eye_index_knuckle | 8/8 | 8.75 |" in text  # 1.5 * 5.83 cm


def test_surface_and_centre_rays_replace_the_push_back_on_the_same_points() -> None:
    """`_surface` rays go through the joints as the camera saw them (each joint moved back toward
    the camera by the push back the pointer applied), `_centre` rays through the joints pushed
    to their anthropometric centres, whatever the pointer applied."""
    shoulder, wrist = np.array([0.1, -0.3, 1.0]), np.array([0.2, -0.1, 1.1])
    p = RayPoints(raw_point=None, shoulder=shoulder, wrist=wrist)
    applied = {"shoulder": 0.04, "elbow": 0.035, "wrist": 0.025}
    ray = ray_of("shoulder_wrist_surface", p, applied)
    assert ray is not None
    for seen, centre, d in ((ray.origin, shoulder, 0.04), (ray.through, wrist, 0.025)):
        assert np.linalg.norm(centre) - np.linalg.norm(seen) == pytest.approx(d)
        assert np.cross(seen, centre) == pytest.approx(np.zeros(3), abs=1e-12)  # same view ray
        assert behind_surface(seen[None], np.array([d]))[0] == pytest.approx(centre)
    plain = ray_of("shoulder_wrist", p, applied)
    none = ray_of("shoulder_wrist_surface", p, {"shoulder": 0.0, "wrist": 0.0})
    assert plain is not None and none is not None
    assert none.origin == pytest.approx(plain.origin) and none.through == pytest.approx(
        plain.through
    )
    # pushed back by the anthropometric depths, from a pointer that applied none or all of them
    centre = ray_of("shoulder_wrist_centre", p, {})
    assert centre is not None
    assert np.linalg.norm(centre.origin) - np.linalg.norm(shoulder) == pytest.approx(0.04)
    assert np.linalg.norm(centre.through) - np.linalg.norm(wrist) == pytest.approx(0.025)
    same = ray_of("shoulder_wrist_centre", p, applied)
    assert same is not None and same.origin == pytest.approx(shoulder)
    assert ray_of("shoulder_fingertip_surface", p, applied) is None  # no elbow: no fingertip
