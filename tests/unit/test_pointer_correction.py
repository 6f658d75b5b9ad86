"""The per-hand table correction: fit, leave-one-out scoring, file checks, and the pointer using it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lab.evaluate.accuracy import Gesture, Sample
from lab.evaluate.correction_analysis import corrected_loo, fit_correction
from schemas.pose import People2D
from services.pointer.correction import (
    CorrectionError,
    HandCorrection,
    PointingCorrection,
    fit_hand,
    leave_one_out,
    load_correction,
)
from services.pointer.service import Pointer
from services.workspace.model import WorkspaceModel
from settings import SettingsError
from tests.helpers.pointer_scene import (
    CORNERS,
    decoded_frame,
    depth_with,
    people_of,
    person_at,
    scene_settings,
)

TARGETS = np.array(
    [
        *([0.12, 0.12], [0.32, 0.12], [0.5, 0.12], [0.68, 0.12]),
        *([0.22, 0.3], [0.4, 0.3], [0.58, 0.3]),
        *([0.12, 0.45], [0.4, 0.45], [0.68, 0.45]),
    ]
)
# A systematic miss like arm-line aiming: overshoot away from the operator (-y) growing with
# distance, a little sideways spread, and a constant offset.
BIAS = np.array([[1.04, 0.02, -0.01], [0.0, 1.12, -0.05]])


def _biased(xy: np.ndarray) -> np.ndarray:
    return HandCorrection(BIAS).apply(xy)


def test_fit_inverts_an_affine_miss() -> None:
    corr = fit_hand(_biased(TARGETS), TARGETS)
    assert np.allclose(corr.apply(_biased(TARGETS)), TARGETS, atol=2e-4)
    few = fit_hand(_biased(TARGETS[:3]), TARGETS[:3])  # too few for 6 numbers: an offset
    assert np.allclose(few.matrix[:, :2], np.eye(2))
    with pytest.raises(CorrectionError):
        fit_hand(TARGETS[:3], TARGETS[:2])
    with pytest.raises(CorrectionError):
        fit_hand([[np.nan, 0.0]], [[0.0, 0.0]])


def test_leave_one_out_predicts_an_unseen_target_but_not_noise() -> None:
    rng = np.random.default_rng(1)
    fits = leave_one_out(_biased(TARGETS), TARGETS)
    for k, corr in enumerate(fits):  # the miss is a map: an unseen target is corrected too
        assert np.linalg.norm(corr.apply(_biased(TARGETS[k]))[0] - TARGETS[k]) < 0.005
    noise = TARGETS + rng.normal(0.0, 0.03, TARGETS.shape)  # a random miss per target
    fits = leave_one_out(noise, TARGETS)
    before = np.linalg.norm(noise - TARGETS, axis=1).mean()
    after = np.mean([np.linalg.norm(c.apply(noise[k])[0] - TARGETS[k]) for k, c in enumerate(fits)])
    assert after > 0.7 * before  # nothing systematic to learn: no miracle


def _samples(
    role: str, side: str, base: int
) -> tuple[list[Gesture], dict[tuple[str, int], list[Sample]]]:
    rng = np.random.default_rng(base)
    gestures, samples = [], {}
    for k, (t, g) in enumerate(zip(TARGETS, _biased(TARGETS), strict=True)):
        gesture = Gesture(base + k, f"T{k + 1}", role, side)  # type: ignore[arg-type]
        gestures.append(gesture)
        truth = np.array([t[0], t[1], 0.0])
        pts = [np.array([*(g + rng.normal(0, 0.004, 2)), 0.0]) for _ in range(20)]
        for mode in ("deixis", "reference"):
            samples[(mode, gesture.index)] = [
                Sample(i, p, truth, p, truth) for i, p in enumerate(pts)
            ]
    return gestures, samples


def test_corrected_loo_and_the_fitted_file(tmp_path: Path) -> None:
    g1, s1 = _samples("dominant", "right", 0)
    g2, s2 = _samples("non_dominant", "left", 100)
    gestures, samples = g1 + g2, {**s1, **s2}
    raw = np.mean([s.error_camera_m for k, v in samples.items() if k[0] == "deixis" for s in v])
    out = corrected_loo(gestures, samples, {"dominant": raw, "non_dominant": raw})
    assert out["scoring"] == "leave-one-target-out"
    for role in ("dominant", "non_dominant"):
        assert out[role]["samples"] == 200
        assert out[role]["mean_error_m"] < 0.3 * raw
        assert out[f"ratio_{role}"] < 0.3
        assert set(out[role]["targets"]) == {f"T{k}" for k in range(1, 11)}
    corr = fit_correction(gestures, samples, {"seed": 0})
    assert set(corr.hands) == {"right", "left"}
    path = tmp_path / "corr.json"
    path.write_text(json.dumps(corr.to_json()))
    back = load_correction(path)
    assert np.allclose(back.hands["right"].matrix, corr.hands["right"].matrix)
    assert back.meta["targets"]["left"][0] == "T1"


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("not json", "not JSON"),
        (json.dumps({"kind": "other"}), "not a deixis.PointingCorrection"),
        (json.dumps({"kind": "deixis.PointingCorrection", "version": 9}), "version"),
        (
            json.dumps({"kind": "deixis.PointingCorrection", "version": 1, "hands": {"up": {}}}),
            "unknown hand",
        ),
        (
            json.dumps(
                {
                    "kind": "deixis.PointingCorrection",
                    "version": 1,
                    "hands": {"right": {"matrix": [[0.1, 0, 0], [0, 0.1, 0]]}},
                }
            ),
            "squashes",
        ),
    ],
)
def test_bad_correction_files_say_what_is_wrong(tmp_path: Path, content: str, match: str) -> None:
    path = tmp_path / "c.json"
    path.write_text(content)
    with pytest.raises(CorrectionError, match=match):
        load_correction(path)
    with pytest.raises(CorrectionError, match="cannot read"):
        load_correction(tmp_path / "missing.json")


def test_pointer_applies_the_correction_to_deixis_mode_only(tmp_path: Path) -> None:
    tilted = CORNERS.copy()
    tilted[:, 2] += 0.2 * CORNERS[:, 1]
    ws = WorkspaceModel.from_corners("cam0", tilted)
    shift = PointingCorrection(
        {"right": HandCorrection(np.array([[1.0, 0.0, 0.05], [0.0, 1.0, 0.0]]))}, {}
    )
    path = tmp_path / "corr.json"
    path.write_text(json.dumps(shift.to_json()))
    overrides = ['pointer.modes=["deixis", "reference"]', f"pointer.correction_file={path}"]
    pointer = Pointer(scene_settings(overrides), ws)
    plain = Pointer(scene_settings(overrides[:1]), ws)
    shoulder = np.array([0.0, -0.2, 0.6])
    target = np.array([0.1, 0.1, 1.2 + 0.02])
    pts = {"right_shoulder": shoulder, "right_wrist": shoulder + 0.5 * (target - shoulder)}
    depth, person = depth_with(pts), person_at(pts)
    for seq in range(6):
        people = People2D(
            camera_id="cam0",
            frame_seq=seq,
            frame_stamp=100.0,
            stamp=100.0,
            width=640,
            height=480,
            people=[person],
            backend="simulated",
            inference_ms=1.0,
        )
        got = {(m.mode, m.hand): m for m in pointer.process(people, decoded_frame(depth, seq))}
        ref = {(m.mode, m.hand): m for m in plain.process(people, decoded_frame(depth, seq))}
    mine, base = got[("deixis", "right")], ref[("deixis", "right")]
    assert mine.filter == "moving_average+correction" and base.filter == "moving_average"
    assert mine.point_workplane is not None and base.point_workplane is not None
    assert mine.point_workplane.x - base.point_workplane.x == pytest.approx(0.05, abs=1e-9)
    assert mine.point_workplane.y == pytest.approx(base.point_workplane.y, abs=1e-9)
    assert abs(mine.point_workplane.z) < 1e-9  # still on the table
    assert got[("reference", "right")].point == ref[("reference", "right")].point
    with pytest.raises(SettingsError, match="correction_file"):
        Pointer(scene_settings([f"pointer.correction_file={tmp_path / 'nope.json'}"]), ws)


def test_a_table_map_stretches_the_points_covariance_as_it_stretches_the_point(
    tmp_path: Path,
) -> None:
    """A correction that scales x by 1.5 scales the covariance's noise part (all but the bias
    prior's b^2 I, which is the map's output error, not its input's) by 1.5^2 in x."""
    ws = WorkspaceModel.from_corners("cam0", CORNERS)
    stretch = PointingCorrection(
        {"right": HandCorrection(np.array([[1.5, 0.0, -0.1], [0.0, 1.0, 0.0]]))}, {}
    )
    path = tmp_path / "corr.json"
    path.write_text(json.dumps(stretch.to_json()))
    pointer = Pointer(scene_settings([f"pointer.correction_file={path}"]), ws)
    plain = Pointer(scene_settings(), ws)
    shoulder = np.array([0.0, -0.2, 0.6])
    target = np.array([0.1, 0.1, 1.2 + 0.02])
    rng = np.random.default_rng(3)
    for seq in range(6):  # a wrist that trembles, so the window has a spread
        wrist = shoulder + 0.5 * (target - shoulder) + rng.normal(0.0, 0.004, 3)
        pts = {"right_shoulder": shoulder, "right_wrist": wrist}
        people = people_of(person_at(pts), seq, 100.0 + seq / 30)
        depth = depth_with(pts)
        mine = {m.hand: m for m in pointer.process(people, decoded_frame(depth, seq))}["right"]
        base = {m.hand: m for m in plain.process(people, decoded_frame(depth, seq))}["right"]
    assert mine.covariance is not None and base.covariance is not None
    b2 = base.bias_sigma_m**2  # type: ignore[operator]
    assert base.covariance.xx - b2 > 1e-7  # a noise part to stretch (over (0.3 mm)^2)
    assert mine.bias_sigma_m == base.bias_sigma_m
    assert mine.covariance.xx - b2 == pytest.approx(2.25 * (base.covariance.xx - b2), rel=1e-6)
    assert mine.covariance.yy - b2 == pytest.approx(base.covariance.yy - b2, rel=1e-6)
    assert mine.covariance.xy == pytest.approx(1.5 * base.covariance.xy, rel=1e-6, abs=1e-15)
