"""The probabilistic snap: still runs, the pick and place posteriors, and the sequential test
through the strategies, point by point as the service would ask."""

from __future__ import annotations

import math

import numpy as np
import pytest

from schemas.action import SelectionGoal
from schemas.base import WORKPLANE_FRAME, Point3
from schemas.pointer import PointedPoint, TableCovariance
from services.snap.base import (
    Decision,
    Evidence,
    PointSample,
    Selected,
    Strategy,
    TargetObject,
    Waiting,
)
from services.snap.evidence import PointHistory
from services.snap.gesture_pick import GesturePick
from services.snap.gesture_place import GesturePlace
from services.snap.posterior import (
    area_masses,
    mean_covariance,
    pick_posterior,
    place_posterior,
    still_run,
)
from settings import SettingsError, load_settings
from settings.snap import AreaConfig, SnapSettings

S = SnapSettings()  # decision = "posterior", the default
P = S.posterior
T0 = 1000.0
FPS = 30.0
#: Four bolts on a 40 cm square, as `deixis evaluate pick` lays them out at l = 40.
APART = [
    TargetObject("B1", "bolt", "bolt", 0.20, 0.15),
    TargetObject("B2", "bolt", "bolt", 0.60, 0.15),
    TargetObject("B3", "bolt", "bolt", 0.60, 0.55),
    TargetObject("B4", "bolt", "bolt", 0.20, 0.55),
]
#: Two bolts 4 cm apart.
CLOSE = [
    TargetObject("L", "bolt", "bolt", 0.38, 0.30),
    TargetObject("R", "bolt", "bolt", 0.42, 0.30),
]


def held(x: float, y: float, n: int, *, start: int = 0, jitter: float = 0.002) -> list[PointSample]:
    """n points held at (x, y) with a few millimetres of alternating jitter, at 30 fps."""
    return [
        PointSample(T0 + (start + i) / FPS, x + jitter * (-1) ** i, y - jitter * (-1) ** (i // 2))
        for i in range(n)
    ]


def approach(x: float, y: float, n: int, from_m: float = 0.25) -> list[PointSample]:
    """n points moving in on (x, y) from `from_m` away along +x, ending one step short."""
    step = from_m / n
    return [PointSample(T0 + i / FPS, x + from_m - i * step, y) for i in range(n)]


def first_decision(
    strategy: Strategy, samples: list[PointSample], objects: list[TargetObject] = APART
) -> tuple[int, Decision]:
    """Ask after every point, as the service does; the first Selected (or the last Waiting)
    and how many points had arrived."""
    d: Decision = Waiting("nothing yet")
    for k in range(1, len(samples) + 1):
        ev = Evidence(
            now=samples[k - 1].stamp + 0.01,
            since=T0 - 1.0,
            points={"right": samples[:k]},
            objects=objects,
        )
        d = strategy.decide(ev)
        if isinstance(d, Selected):
            return k, d
    return len(samples), d


# --- posterior.py -------------------------------------------------------------------------------


def test_the_still_run_starts_where_the_hand_stopped() -> None:
    samples = approach(0.2, 0.15, 10) + held(0.2, 0.15, 8, start=10)
    run = still_run(samples, P.still_radius_m, P.fallback_bias_sigma_m)
    assert run is not None
    # The held points plus the last approach points that already lie within the radius.
    assert 8 <= run.n <= 10 and run.spread_m <= P.still_radius_m
    assert abs(run.mean[0] - 0.2) < 0.01 and abs(run.mean[1] - 0.15) < 0.003
    assert still_run([], 0.02, 0.01) is None


def test_without_covariance_the_mean_has_the_fallback_bias_and_the_measured_spread() -> None:
    samples = held(0.3, 0.3, 10, jitter=0.004)
    run = still_run(samples, 0.02, 0.015)
    assert run is not None and run.n == 10 and not run.carried
    pts = np.array([(s.x, s.y) for s in samples])
    expected = 0.015**2 * np.eye(2) + np.cov(pts.T, ddof=1) / 10
    assert np.allclose(run.cov, expected, rtol=1e-12, atol=1e-15)


def test_with_covariance_only_the_noise_averages_away() -> None:
    # Each point: bias 1 cm (in the covariance) plus 4 mm x / 2 mm y noise.
    cov = (0.01**2 + 0.004**2, 0.0, 0.01**2 + 0.002**2)
    samples = [PointSample(T0 + i / FPS, 0.3, 0.3, 0.0, cov, 0.01) for i in range(16)]
    s = mean_covariance(samples, np.array([(p.x, p.y) for p in samples]), 0.05)
    assert np.allclose(s, np.diag([0.01**2 + 0.004**2 / 16, 0.01**2 + 0.002**2 / 16]))
    # A point without bias_sigma_m: all of its covariance is noise, the fallback is the bias.
    nobias = [PointSample(T0, 0.3, 0.3, 0.0, (1e-4, 0.0, 1e-4), None)] * 4
    s = mean_covariance(nobias, np.zeros((4, 2)), 0.02)
    assert np.allclose(s, (0.02**2 + 1e-4 / 4) * np.eye(2))


def test_the_pick_posterior_is_a_normal_likelihood_with_a_uniform_prior() -> None:
    centres = np.array([[0.0, 0.0], [0.04, 0.0]])
    cov = 0.01**2 * np.eye(2)
    p = pick_posterior((0.01, 0.0), cov, centres, 0.0)
    # log odds: (0.03^2 - 0.01^2) / (2 * 0.01^2) = 4
    assert math.isclose(p[0] / p[1], math.exp(4.0), rel_tol=1e-6)
    assert math.isclose(float(p.sum()), 1.0)
    mid = pick_posterior((0.02, 0.0), cov, centres, 0.003)
    assert np.allclose(mid, [0.5, 0.5])


def _phi(z: float) -> float:
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))


def test_place_mass_against_closed_forms() -> None:
    mean = (0.3, 0.2)
    corr = np.array([[4e-4, 1.5e-4], [1.5e-4, 1e-4]])  # correlated, anisotropic
    huge = [(-10.0, -10.0), (-10.0, 10.0), (10.0, 10.0), (10.0, -10.0)]
    assert area_masses(mean, corr, [huge])[0] == 1.0
    # A half-plane through the mean holds half the mass, whatever the covariance.
    half = [(0.3, -10.0), (0.3, 10.0), (10.0, 10.0), (10.0, -10.0)]
    assert abs(area_masses(mean, corr, [half])[0] - 0.5) < 1e-12
    # A half-plane one sigma off: 1 - Phi(1).
    sigma = 0.01
    iso = sigma**2 * np.eye(2)
    off = [(0.31, -10.0), (0.31, 10.0), (10.0, 10.0), (10.0, -10.0)]
    assert abs(area_masses(mean, iso, [off])[0] - (1.0 - _phi(1.0))) < 0.01
    # A square of half-side h around the mean: (2 Phi(h / sigma) - 1)^2.
    h = 0.012
    sq = [(0.3 - h, 0.2 - h), (0.3 - h, 0.2 + h), (0.3 + h, 0.2 + h), (0.3 + h, 0.2 - h)]
    assert abs(area_masses(mean, iso, [sq])[0] - (2 * _phi(h / sigma) - 1) ** 2) < 0.015
    # Deterministic: the same inputs give the same numbers on every call.
    again = area_masses(mean, iso, [sq, off])
    assert np.array_equal(again, area_masses(mean, iso, [sq, off]))


def test_the_place_posterior_is_normalised_over_the_areas() -> None:
    left = [(0.0, 0.0), (0.0, 1.0), (0.3, 1.0), (0.3, 0.0)]
    right = [(0.3, 0.0), (0.3, 1.0), (0.6, 1.0), (0.6, 0.0)]
    centres = [(0.15, 0.5), (0.45, 0.5)]
    w = place_posterior((0.3, 0.5), 1e-4 * np.eye(2), [left, right], centres)
    assert np.allclose(w.probs, [0.5, 0.5], atol=1e-12) and np.allclose(w.sure, [0.5, 0.5])
    # Just outside the right one: all of the areas' mass is its, but not the point's mass.
    edge = place_posterior((0.61, 0.5), 1e-4 * np.eye(2), [left, right], centres)
    assert edge.probs[1] == 1.0 and abs(edge.sure[1] - (1.0 - _phi(1.0))) < 0.01
    # Far outside both: each area a blob of its own size, the nearer one more probable.
    far = place_posterior((2.0, 0.5), 1e-4 * np.eye(2), [left, right], centres)
    assert far.probs[1] > far.probs[0] and math.isclose(float(far.probs.sum()), 1.0)
    assert not far.sure.any()


# --- the sequential test, through the strategies -----------------------------------------------


def test_a_clear_gesture_at_an_isolated_object_decides_in_fewer_than_15_samples() -> None:
    samples = approach(0.60, 0.55, 12) + held(0.60, 0.55, 30, start=12)
    k, d = first_decision(GesturePick(SelectionGoal(), S), samples)
    assert isinstance(d, Selected), d
    r = d.result
    assert (r.target_id, r.decision, r.ambiguous) == ("B3", "posterior", False)
    assert r.samples is not None and P.min_samples <= r.samples < 15
    assert k - 12 < 15  # points after the approach ended
    assert r.candidates[0].id == "B3" and r.candidates[0].probability is not None
    assert r.candidates[0].probability >= P.threshold
    assert r.confidence >= P.threshold


def test_a_point_midway_between_two_objects_waits_for_the_deadline_then_is_ambiguous() -> None:
    samples = held(0.40, 0.30, 45)
    pick = GesturePick(SelectionGoal(), S)
    before = int(P.deadline_s * FPS)  # still for less than the deadline
    for k in range(P.min_samples, before):
        ev = Evidence(samples[k - 1].stamp + 0.01, T0 - 1, {"right": samples[:k]}, CLOSE)
        d = pick.decide(ev)
        assert isinstance(d, Waiting) and d.text.startswith("deciding: "), (k, d)
    k, d = first_decision(pick, samples, CLOSE)
    assert isinstance(d, Waiting) and d.text.startswith("ambiguous: "), d
    assert " L " in d.text and " R " in d.text
    k, d = first_decision(GesturePick(SelectionGoal(allow_ambiguous=True), S), samples, CLOSE)
    assert isinstance(d, Selected) and d.result.ambiguous and d.result.decision == "deadline"
    assert {c.id for c in d.result.candidates} == {"L", "R"}
    assert all(c.probability is not None and c.probability > 0.4 for c in d.result.candidates)
    assert k >= before


def test_a_moving_hand_never_decides() -> None:
    for speed in (0.5, 1.0):  # m/s across the table
        step = speed / FPS
        moving = [PointSample(T0 + i / FPS, 0.1 + i * step % 0.5, 0.35) for i in range(60)]
        for strategy in (GesturePick(SelectionGoal(), S), GesturePlace(SelectionGoal(), S)):
            _, d = first_decision(strategy, moving)
            assert isinstance(d, Waiting) and d.text.startswith("pointing not stable yet"), d


def test_an_object_too_far_is_not_pointed_at() -> None:
    _, d = first_decision(GesturePick(SelectionGoal(), S), held(0.40, 0.35, 40))
    assert isinstance(d, Waiting) and d.text.startswith("not pointing at an object: nearest")


def test_a_group_restricts_the_posterior() -> None:
    objects = [*CLOSE[:1], TargetObject("S", "screwdriver", "screwdriver", 0.42, 0.30)]
    goal = SelectionGoal(group="bolt")
    _, d = first_decision(GesturePick(goal, S), held(0.415, 0.30, 30), objects)
    assert isinstance(d, Selected) and d.result.target_id == "L", d


def test_gesture_place_integrates_the_areas() -> None:
    place = GesturePlace(SelectionGoal(task="place"), S)
    _, d = first_decision(place, held(0.12, 0.45, 30))  # the centre of the default "left"
    assert isinstance(d, Selected), d
    r = d.result
    assert (r.kind, r.target_id, r.decision, r.distance_m) == ("area", "left", "posterior", 0.0)
    assert r.samples is not None and r.samples < 15
    assert r.candidates[0].probability is not None and r.candidates[0].probability >= 0.95
    # On the edge between two adjacent areas: half each, ambiguous at the deadline.
    split = SnapSettings(
        areas=[
            AreaConfig(id="a", center=(0.30, 0.30), size=(0.10, 0.10)),
            AreaConfig(id="b", center=(0.40, 0.30), size=(0.10, 0.10)),
        ],
        vocabulary=[],
    )
    _, d = first_decision(GesturePlace(SelectionGoal(task="place"), split), held(0.35, 0.3, 45))
    assert isinstance(d, Waiting) and d.text.startswith("ambiguous: "), d
    # Still just outside an area (a hand homing in from outside): no early decision on the
    # normalised posterior, the deadline takes the area.
    k, d = first_decision(place, held(0.12 + 0.09, 0.45, 45))
    assert isinstance(d, Selected) and d.result.decision == "deadline", d
    assert d.result.target_id == "left" and k >= int(P.deadline_s * FPS)
    far = S.model_copy(update={"max_area_distance_m": 0.05})
    _, d = first_decision(GesturePlace(SelectionGoal(task="place"), far), held(0.40, 0.30, 30))
    assert isinstance(d, Waiting) and d.text.startswith("not pointing at an area")


def test_the_window_rule_is_still_there() -> None:
    window = S.model_copy(update={"decision": "window"})
    k, d = first_decision(GesturePick(SelectionGoal(), window), held(0.60, 0.55, 30))
    assert isinstance(d, Selected) and d.result.decision == "window"
    assert (k, d.result.samples) == (15, 15)


def test_points_carry_their_covariance_into_the_evidence() -> None:
    h = PointHistory()
    p = Point3(frame=WORKPLANE_FRAME, x=0.3, y=0.2, z=0.0)
    msg = PointedPoint(
        camera_id="cam",
        hand="right",
        valid=True,
        point=p,
        point_workplane=p,
        covariance=TableCovariance(xx=4e-4, xy=1e-5, yy=3e-4),
        bias_sigma_m=0.015,
        frame_seq=1,
        frame_stamp=T0,
        stamp=T0,
    )
    assert h.add(msg)
    sample = h.since(0.0)["right"][0]
    assert (sample.cov, sample.bias_sigma_m) == ((4e-4, 1e-5, 3e-4), 0.015)
    assert h.add(msg.model_copy(update={"covariance": None, "bias_sigma_m": None, "frame_seq": 2}))
    assert h.since(0.0)["right"][1].cov is None


def test_bad_posterior_settings_say_what_to_fix() -> None:
    s = load_settings(overrides=['snap.decision="window"'], environ={})
    assert s.snap.decision == "window" and s.snap.posterior.threshold == 0.95
    for bad, where in [
        ('snap.decision="vote"', r"snap\.decision"),
        ("snap.posterior.threshold=1.5", r"snap\.posterior\.threshold"),
        ("snap.posterior.min_samples=1", r"snap\.posterior\.min_samples"),
        ("snap.posterior.ambiguity_floor=0.04", r"snap\.posterior.*raise ambiguity_floor"),
        ("snap.posterior.still_radius=0.02", r"snap\.posterior\.still_radius.*spelling"),
    ]:
        with pytest.raises(SettingsError, match=where):
            load_settings(overrides=[bad], environ={})
