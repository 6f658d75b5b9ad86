"""The pointed point's table covariance: keypoint and depth noise propagated through the ray
(checked against Monte Carlo), the window's spread, the bias prior, and the pointer carrying it."""

from __future__ import annotations

import numpy as np
import pytest

from schemas.pointer import TableCovariance
from schemas.pose import People2D, Person2D
from services.geometry import project
from services.pointer.locate import Observation
from services.pointer.rays import RAY_MODELS, Ray, make_ray
from services.pointer.service import Pointer
from services.pointer.smoothing import MovingAverage, OneEuro, Passthrough
from services.pointer.uncertainty import (
    NoiseModel,
    depth_sigma_m,
    hit_covariance,
    hits_xy,
    parameters,
    psd,
    rays_batch,
    total_covariance,
    window_covariance,
)
from services.workspace.model import WorkspaceModel
from settings import SettingsError, load_settings
from tests.helpers.pointer_scene import (
    CORNERS,
    INTR,
    decoded_frame,
    depth_with,
    people_of,
    person_at,
    scene_settings,
)

BEHIND = {"shoulder": 0.04, "elbow": 0.035, "wrist": 0.025}
NOISE = NoiseModel(
    {
        "shoulder": 5.1,
        "elbow": 5.5,
        "wrist": 3.2,
        "index": 3.2,
        "eye": 3.2,
        "eyes": 2.3,
        "fingertip": 2.0,
    },
    0.08,
    0.055,
    0.01,
)
# A right arm pointing down-forward at the table 1.2 m from the camera, elbow bent ~15 deg.
ARM = {
    "shoulder": np.array([0.05, -0.25, 0.6]),
    "elbow": np.array([0.07, -0.12, 0.78]),
    "wrist": np.array([0.1, -0.02, 0.9]),
    "index": np.array([0.11, 0.0, 0.94]),
    "eye": np.array([0.0, -0.3, 0.52]),
    "eyes": np.array([-0.03, -0.3, 0.52]),
    "fingertip": np.array([0.127, 0.07, 1.008]),
}


def observed(
    joints: dict[str, np.ndarray], behind: dict[str, float], score: float = 0.9
) -> dict[str, Observation]:
    """What the camera sees of joint centres: their pixel, and the depth of the surface
    `behind[j]` in front of each along its viewing ray."""
    out = {}
    for j, p in joints.items():
        u, v = project(INTR, p)[0]
        surface = p - behind.get(j, 0.0) * p / np.linalg.norm(p)
        out[j] = Observation(float(u), float(v), score, float(surface[2]))
    return out


def table(scale: float = 1.0) -> WorkspaceModel:
    return WorkspaceModel.from_corners("cam0", CORNERS * scale)


def test_depth_noise_model_is_the_d415_rms_formula() -> None:
    # 1.2 m, fx 500 px, subpixel 0.08, baseline 55 mm: 1.44 * 0.08 / 27.5 = 4.2 mm
    assert depth_sigma_m(1.2, 500.0, 0.08, 0.055) == pytest.approx(0.0041891, rel=1e-4)
    assert depth_sigma_m(2.4, 500.0, 0.08, 0.055) == pytest.approx(
        4 * depth_sigma_m(1.2, 500.0, 0.08, 0.055)
    )


def test_zero_noise_gives_a_zero_noise_part_and_only_the_bias_remains() -> None:
    ws = table()
    for model in RAY_MODELS:
        cov = hit_covariance(
            model, observed(ARM, BEHIND), INTR, ws.plane, ws.frame, BEHIND, NoiseModel.zero()
        )
        assert cov is not None and np.array_equal(cov, np.zeros((2, 2)))
    still = np.tile([0.3, 0.2], (5, 1))
    assert np.array_equal(total_covariance(np.zeros((2, 2)), still, 0.0), np.zeros((2, 2)))
    assert np.allclose(total_covariance(np.zeros((2, 2)), still, 0.03), 0.03**2 * np.eye(2))


def test_depth_noise_grows_as_range_squared() -> None:
    """The whole scene twice as far (about the camera): same pixels, the hit twice as far out;
    depth sigma grows as z^2, so the hit's sigma from depth noise grows 4x (variance 16x)."""
    depth_only = NoiseModel({}, 0.08, 0.055, 0.0)
    near, far = table(1.0), table(2.0)
    arm2 = {j: 2.0 * p for j, p in ARM.items()}
    for model in ("shoulder_wrist", "elbow_wrist", "eye_index"):
        c1 = hit_covariance(model, observed(ARM, {}), INTR, near.plane, near.frame, {}, depth_only)
        c2 = hit_covariance(model, observed(arm2, {}), INTR, far.plane, far.frame, {}, depth_only)
        assert c1 is not None and c2 is not None and np.trace(c1) > 0
        assert np.trace(c2) / np.trace(c1) == pytest.approx(16.0, rel=0.02)
    # blend's nonlinear part grows faster: the relative depth noise, sigma_z / z, doubles too.
    c1 = hit_covariance("blend", observed(ARM, {}), INTR, near.plane, near.frame, {}, depth_only)
    c2 = hit_covariance("blend", observed(arm2, {}), INTR, far.plane, far.frame, {}, depth_only)
    assert c1 is not None and c2 is not None and np.trace(c2) / np.trace(c1) > 15.5
    # Pixel noise alone grows only as the range: the same pixel error, twice the lever.
    px_only = NoiseModel({"shoulder": 5.0, "wrist": 3.0}, 0.0, 0.055, 0.0)
    c1 = hit_covariance(
        "shoulder_wrist", observed(ARM, {}), INTR, near.plane, near.frame, {}, px_only
    )
    c2 = hit_covariance(
        "shoulder_wrist", observed(arm2, {}), INTR, far.plane, far.frame, {}, px_only
    )
    assert c1 is not None and c2 is not None
    assert np.trace(c2) / np.trace(c1) == pytest.approx(4.0, rel=0.02)


def test_a_grazing_ray_is_longer_along_the_ray_than_across() -> None:
    """A ray meeting the table at a shallow angle: a small tilt slides the hit far along it."""
    ws = table()
    shoulder = np.array([-0.3, 0.0, 1.05])  # 15 cm above the table
    target = np.array([0.3, 0.05, 1.2])
    wrist = shoulder + 0.4 * (target - shoulder)
    obs = observed({"shoulder": shoulder, "wrist": wrist}, {})
    cov = hit_covariance("shoulder_wrist", obs, INTR, ws.plane, ws.frame, {}, NOISE)
    assert cov is not None
    along = ws.to_workplane(target)[0, :2] - ws.to_workplane(shoulder)[0, :2]
    along /= np.linalg.norm(along)
    across = np.array([-along[1], along[0]])
    var_along, var_across = along @ cov @ along, across @ cov @ across
    assert var_along > 4.0 * var_across


@pytest.mark.parametrize("model", RAY_MODELS)
def test_the_jacobian_matches_monte_carlo(model: str) -> None:
    """Every parameter drawn from its Gaussian (fixed seed), the hits' covariance against
    J diag(sigma^2) J^T: each principal variance within 15 %."""
    ws = table()
    obs = observed(ARM, BEHIND, score=0.8)
    cov = hit_covariance(model, obs, INTR, ws.plane, ws.frame, BEHIND, NOISE)
    par = parameters(model, obs, BEHIND, NOISE, INTR.fx)
    assert cov is not None and par is not None
    rng = np.random.default_rng(13)
    draws = par.values + rng.standard_normal((6000, par.values.size)) * par.sigmas
    xy = hits_xy(model, par.joints, draws, INTR, ws.plane, ws.frame)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    assert len(xy) > 5900
    mc = np.cov(xy, rowvar=False)
    # Whitened by the Jacobian's covariance, Monte Carlo's should be the identity.
    w, v = np.linalg.eigh(cov)
    white = v / np.sqrt(w)
    ratios = np.linalg.eigvalsh(white.T @ mc @ white)
    assert np.all(ratios > 0.85) and np.all(ratios < 1.15), ratios


def test_the_batched_rays_are_make_ray() -> None:
    """uncertainty.py casts thousands of nudged rays at once: the same rays, row by row."""
    rng = np.random.default_rng(2)
    joints = {j: p + rng.normal(0, 0.05, (200, 3)) for j, p in ARM.items()}
    joints["elbow"][:5] = (joints["shoulder"][:5] + joints["wrist"][:5]) / 2  # straight arms
    for model in RAY_MODELS:
        origins, throughs = rays_batch(model, joints)
        for r in range(200):
            ray = make_ray(model, {j: p[r] for j, p in joints.items()})
            assert isinstance(ray, Ray)
            assert np.allclose(ray.origin, origins[r], atol=1e-12), (model, r)
            assert np.allclose(ray.through, throughs[r], atol=1e-12), (model, r)


def test_covariances_are_always_positive_semi_definite() -> None:
    rng = np.random.default_rng(4)
    ws = table()
    for _ in range(40):
        arm = {j: p + rng.normal(0, 0.03, 3) for j, p in ARM.items()}
        obs = observed(arm, BEHIND, score=float(rng.uniform(0.3, 1.0)))
        model = str(rng.choice(RAY_MODELS))
        cov = hit_covariance(model, obs, INTR, ws.plane, ws.frame, BEHIND, NOISE)
        hits = rng.normal(0.3, 0.01, (int(rng.integers(1, 8)), 2))
        total = total_covariance(cov, hits, float(rng.uniform(0, 0.05)))
        for c in (c for c in (cov, total) if c is not None):
            assert np.allclose(c, c.T) and np.linalg.eigvalsh(c).min() >= -1e-18
            TableCovariance(xx=c[0, 0], xy=c[0, 1], yy=c[1, 1])  # the schema's own check
    # Rank one (one hit direction only) and a rounding-negative input stay valid.
    line = np.array([[1e-4, 2e-4], [2e-4, 4e-4]]) * (1 + 1e-12)
    fixed = psd(line - 1e-20 * np.eye(2))
    TableCovariance(xx=fixed[0, 0], xy=fixed[0, 1], yy=fixed[1, 1])


def test_window_spread_is_the_covariance_of_the_mean() -> None:
    hits = np.array([[0.0, 0.0], [0.02, 0.0], [0.0, 0.02], [0.02, 0.02]])
    assert np.allclose(window_covariance(hits), np.cov(hits, rowvar=False) / 4)
    assert np.array_equal(window_covariance(hits[:1]), np.zeros((2, 2)))
    frame = np.diag([4e-4, 1e-4])
    total = total_covariance(frame, hits, 0.01)
    assert np.allclose(total, frame / 4 + np.cov(hits, rowvar=False) / 4 + 1e-4 * np.eye(2))


def test_filters_hold_the_hits_their_output_stands_on() -> None:
    avg, euro, none = MovingAverage(window=3, max_misses=1), OneEuro(recent=3), Passthrough()
    for i in range(5):
        p = np.array([float(i), 0.0, 0.0])
        for f in (avg, euro, none):
            f.update(p, i / 30)
    assert [h[0] for h in avg.held()] == [2.0, 3.0, 4.0]
    assert [h[0] for h in euro.held()] == [2.0, 3.0, 4.0]
    assert [h[0] for h in none.held()] == [4.0]
    for f in (avg, euro, none):
        f.update(None, 0.2)
    assert len(avg.held()) == 3 and len(euro.held()) == 3 and none.held() == []
    for f in (avg, euro):
        f.update(None, 0.23)  # a second miss > max_misses (avg) ...
    assert avg.held() == []
    euro.reset()
    assert euro.held() == []


def test_bad_uncertainty_settings_say_what_to_fix() -> None:
    for bad, where in (
        ("pointer.uncertainty.bias_sigma_m=-0.01", "pointer.uncertainty.bias_sigma_m"),
        ("pointer.uncertainty.baseline_m=0", "pointer.uncertainty.baseline_m"),
        ("pointer.uncertainty.keypoint_sigma_px.wrist=-1", "keypoint_sigma_px.wrist"),
        ('pointer.ray="nose_toe"', "pointer.ray"),
        ("pointer.uncertainty.sigma=1", "pointer.uncertainty.sigma"),
    ):
        with pytest.raises(SettingsError, match=where.replace(".", r"\.")):
            scene_settings([bad])
    s = scene_settings(["pointer.uncertainty.bias_sigma_m=0.02", 'pointer.ray="blend"'])
    assert s.pointer.uncertainty.bias_sigma_m == 0.02 and s.pointer.ray == "blend"
    assert load_settings().pointer.ray == "sight_fingertip"


def _people(person: Person2D, seq: int) -> People2D:
    return people_of(person, seq)


def test_pointed_points_carry_their_ray_and_covariance() -> None:
    """deixis: the chosen ray and a covariance wider than the bias alone (keypoint and depth
    noise); reference: shoulder_wrist, and its window's spread (none: the frames are the same)
    plus the bias; an invalid point carries none."""
    settings = load_settings(
        overrides=[
            'pointer.modes=["deixis", "reference"]',
            'pointer.ray="elbow_wrist"',
            *(f"pointer.joint_depth_m.{j}=0" for j in ("shoulder", "elbow", "wrist")),
        ]
    )
    tilted = CORNERS.copy()  # the reference's strict box needs some height to hold a point
    tilted[:, 2] += 0.2 * CORNERS[:, 1]
    ws = WorkspaceModel.from_corners("cam0", tilted)
    pointer = Pointer(settings, ws)
    joints = {f"right_{j}": p for j, p in ARM.items() if j in ("shoulder", "elbow", "wrist")}
    depth, person = depth_with(joints), person_at(joints)
    out = []
    for seq in range(6):
        out = pointer.process(_people(person, seq), decoded_frame(depth, seq))
    by = {(m.mode, m.hand): m for m in out}
    deixis, reference = by[("deixis", "right")], by[("reference", "right")]
    bias = settings.pointer.uncertainty.bias_sigma_m
    assert deixis.valid and deixis.ray == "elbow_wrist" and deixis.bias_sigma_m == bias
    assert deixis.covariance is not None
    assert deixis.covariance.xx > bias**2 and deixis.covariance.yy > bias**2
    assert reference.valid and reference.ray == "shoulder_wrist"
    assert reference.covariance is not None and reference.bias_sigma_m == bias
    assert reference.covariance.xx == pytest.approx(bias**2, abs=1e-12)
    assert reference.covariance.xy == pytest.approx(0.0, abs=1e-12)
    # The deixis point is the elbow->wrist line's, not shoulder->wrist's.
    o, t = ARM["elbow"], ARM["wrist"]
    n, d = ws.plane.normal, ws.plane.d
    expected = o - (n @ o + d) / (n @ (t - o)) * (t - o)
    assert deixis.point is not None
    assert np.linalg.norm(np.array(deixis.point.as_tuple()) - expected) < 0.02
    left = by[("deixis", "left")]
    assert not left.valid and left.covariance is None and left.bias_sigma_m is None


@pytest.mark.parametrize(
    "bad", [np.full((2, 2), np.nan), np.array([[1e-4, 1e-3], [1e-3, 1e-4]])], ids=["nan", "not-psd"]
)
def test_a_degenerate_covariance_leaves_the_point_without_one_and_the_pointer_alive(
    bad: np.ndarray, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Found by the deep fuzz run: a hostile frame gave a NaN covariance, TableCovariance refused
    it and the pointer crashed. Now the point goes out valid, with no covariance."""
    import services.pointer.service as pointer_service

    monkeypatch.setattr(pointer_service, "total_covariance", lambda *_: bad)
    settings = scene_settings(['pointer.modes=["deixis"]'])
    tilted = CORNERS.copy()
    tilted[:, 2] += 0.2 * CORNERS[:, 1]
    pointer = Pointer(settings, WorkspaceModel.from_corners("cam0", tilted))
    joints = {f"right_{j}": p for j, p in ARM.items() if j in ("shoulder", "elbow", "wrist")}
    depth, person = depth_with(joints), person_at(joints)
    out = []
    for seq in range(6):
        out = pointer.process(_people(person, seq), decoded_frame(depth, seq))
    right = next(m for m in out if m.hand == "right")
    assert right.valid and right.covariance is None
