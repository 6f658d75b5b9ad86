"""Ray models: which line each one casts, and how `blend` turns with the elbow."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.pointer.rays import (
    FULL_BEND_DEG,
    HAND_PER_FOREARM,
    RAY_MODELS,
    SIGHT_EYE_WEIGHT,
    Ray,
    blend_weight,
    elbow_bend_deg,
    fingertip,
    make_ray,
)

SHOULDER = np.array([0.0, 0.0, 2.0])


def arm(bend_deg: float) -> dict[str, np.ndarray | None]:
    """Upper arm 0.3 m along +x, the forearm 0.25 m turned by `bend_deg` toward +y."""
    elbow = SHOULDER + np.array([0.3, 0.0, 0.0])
    b = math.radians(bend_deg)
    wrist = elbow + 0.25 * np.array([math.cos(b), math.sin(b), 0.0])
    return {"shoulder": SHOULDER, "elbow": elbow, "wrist": wrist, "index": None, "eye": None}


def direction(ray: Ray) -> np.ndarray:
    d = ray.through - ray.origin
    out: np.ndarray = d / np.linalg.norm(d)
    return out


def test_every_model_is_known_and_the_setting_names_them_all() -> None:
    assert set(RAY_MODELS) == {
        "shoulder_wrist",
        "elbow_wrist",
        "eye_index",
        "shoulder_index",
        "blend",
        "shoulder_fingertip",
        "eye_fingertip",
        "sight_fingertip",
    }
    with pytest.raises(ValueError, match="unknown ray model"):
        make_ray("nose_toe", arm(0.0))


def test_bend_angle_of_the_arm() -> None:
    j = arm(20.0)
    assert elbow_bend_deg(j["shoulder"], j["elbow"], j["wrist"]) == pytest.approx(20.0)  # type: ignore[arg-type]
    assert math.isnan(elbow_bend_deg(SHOULDER, SHOULDER, SHOULDER + 1.0))


def test_a_straight_arm_gives_one_line_for_every_arm_model() -> None:
    j = arm(0.0)
    dirs = [
        direction(r)
        for m in ("shoulder_wrist", "elbow_wrist", "blend")
        if isinstance(r := make_ray(m, j), Ray)
    ]
    assert len(dirs) == 3
    for d in dirs:
        assert d == pytest.approx(np.array([1.0, 0.0, 0.0]))


def test_blend_follows_the_forearm_once_the_elbow_is_bent_enough() -> None:
    j = arm(FULL_BEND_DEG + 5.0)
    blend, fore = make_ray("blend", j), make_ray("elbow_wrist", j)
    assert isinstance(blend, Ray) and isinstance(fore, Ray)
    assert direction(blend) == pytest.approx(direction(fore))
    assert blend.through == pytest.approx(j["wrist"])  # it starts at the wrist


def test_blend_halfway_lies_between_the_two_lines() -> None:
    j = arm(FULL_BEND_DEG / 2)
    assert blend_weight(FULL_BEND_DEG / 2) == pytest.approx(0.5)
    long_, fore, blend = (make_ray(m, j) for m in ("shoulder_wrist", "elbow_wrist", "blend"))
    assert isinstance(long_, Ray) and isinstance(fore, Ray) and isinstance(blend, Ray)
    a_long = math.atan2(direction(long_)[1], direction(long_)[0])
    a_fore = math.atan2(direction(fore)[1], direction(fore)[0])
    a_blend = math.atan2(direction(blend)[1], direction(blend)[0])
    assert a_long < a_blend < a_fore
    assert a_blend == pytest.approx((a_long + a_fore) / 2, abs=math.radians(0.5))


def test_a_missing_joint_is_named() -> None:
    j = arm(10.0)
    assert make_ray("eye_index", j) == ["eye", "index"]
    j["elbow"] = None
    assert make_ray("blend", j) == ["elbow"]
    assert make_ray("elbow_wrist", j) == ["elbow"]
    assert isinstance(make_ray("shoulder_wrist", j), Ray)
    assert blend_weight(math.nan) == 0.0


def test_the_fingertip_carries_the_forearm_on_by_a_hand_length() -> None:
    j = arm(25.0)
    e, w = j["elbow"], j["wrist"]
    assert e is not None and w is not None
    tip = fingertip(e, w)
    assert np.linalg.norm(tip - w) == pytest.approx(HAND_PER_FOREARM * 0.25)
    assert direction(Ray(w, tip)) == pytest.approx(direction(Ray(e, w)))
    ray = make_ray("shoulder_fingertip", j)
    assert isinstance(ray, Ray)
    assert ray.origin == pytest.approx(SHOULDER) and ray.through == pytest.approx(tip)
    assert make_ray("eye_fingertip", j) == ["eye"]
    j["eye"] = SHOULDER + np.array([0.0, -0.3, 0.1])
    eye_ray = make_ray("eye_fingertip", j)
    assert isinstance(eye_ray, Ray) and eye_ray.through == pytest.approx(tip)


def test_the_sight_ray_starts_between_shoulder_and_eyes_and_runs_through_the_fingertip() -> None:
    j = arm(10.0)
    assert make_ray("sight_fingertip", j) == ["eyes", "fingertip"]
    eyes = SHOULDER + np.array([0.05, -0.1, 0.25])
    tip = SHOULDER + np.array([0.7, 0.1, -0.2])
    ray = make_ray("sight_fingertip", {**j, "eyes": eyes, "fingertip": tip})
    assert isinstance(ray, Ray)
    assert ray.origin == pytest.approx(SHOULDER + SIGHT_EYE_WEIGHT * (eyes - SHOULDER))
    assert ray.through == pytest.approx(tip)
