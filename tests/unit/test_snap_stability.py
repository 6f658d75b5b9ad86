"""The stability test (last N within r of their mean), pointing windows, ranking, areas."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from services.snap.areas import Area, centroid, contains
from services.snap.base import Evidence, PointSample, TargetObject
from services.snap.nearest import ambiguous, rank
from services.snap.pointing import best_pointing
from services.snap.stability import check
from settings.snap import AreaConfig

coord = st.floats(min_value=-2.0, max_value=2.0, allow_nan=False)
points = st.lists(st.tuples(coord, coord), min_size=1, max_size=40)


@given(points, st.integers(min_value=1, max_value=20), st.floats(min_value=0.001, max_value=1.0))
def test_stable_iff_every_point_of_the_window_is_within_r_of_its_mean(pts, n, r) -> None:  # type: ignore[no-untyped-def]
    s = check(pts, n, r)
    window = pts[-n:]
    if len(window) < n:
        assert not s.stable and s.count == len(window) and s.mean is None
        return
    mx = sum(p[0] for p in window) / n
    my = sum(p[1] for p in window) / n
    spread = max(math.hypot(p[0] - mx, p[1] - my) for p in window)
    assert s.spread_m is not None and math.isclose(s.spread_m, spread, abs_tol=1e-9)
    if abs(spread - r) > 1e-9:
        assert s.stable == (spread <= r)


@given(points, coord, coord)
def test_spread_does_not_depend_on_where_the_window_is(pts, dx, dy) -> None:  # type: ignore[no-untyped-def]
    n = len(pts)
    a = check(pts, n, 0.05)
    b = check([(x + dx, y + dy) for x, y in pts], n, 0.05)
    assert a.spread_m is not None and b.spread_m is not None
    assert math.isclose(a.spread_m, b.spread_m, abs_tol=1e-6)


def test_feedback_says_what_is_missing() -> None:
    assert check([(0.0, 0.0)] * 9, 15, 0.05).describe() == "pointing: 9 of 15 samples"
    wide = [(0.0, 0.0)] * 14 + [(0.0, 0.0762)]
    text = check(wide, 15, 0.05).describe()
    assert text == "pointing not stable yet: spread 7.1 cm", text


def _ev(samples: dict[str, list[PointSample]], now: float) -> Evidence:
    return Evidence(now=now, since=0.0, points=samples)


def test_pointing_needs_fresh_gap_free_samples() -> None:
    steady = [PointSample(10.0 + i / 30, 0.3, 0.2) for i in range(15)]
    now = steady[-1].stamp + 0.05
    assert best_pointing(_ev({"right": steady}, now), 15, 0.05, 0.3, 0.3).stability.stable
    stale = best_pointing(_ev({"right": steady}, now + 2.0), 15, 0.05, 0.3, 0.3)
    assert not stale.stability.stable and stale.text.startswith("no pointing for")
    gap = steady[:7] + [PointSample(s.stamp + 1.0, s.x, s.y) for s in steady[7:]]
    p = best_pointing(_ev({"right": gap}, gap[-1].stamp), 15, 0.05, 0.3, 0.3)
    assert not p.stability.stable and p.stability.count == 8
    assert best_pointing(_ev({}, now), 15, 0.05, 0.3, 0.3).text == "no pointing seen yet"


def test_the_steadier_hand_wins() -> None:
    right = [PointSample(10.0 + i / 30, 0.3 + 0.001 * i, 0.2) for i in range(15)]
    left = [PointSample(10.0 + i / 30, 0.5, 0.2 + 0.01 * i) for i in range(15)]
    p = best_pointing(_ev({"left": left, "right": right}, 10.6), 15, 0.05, 0.3, 0.3)
    assert p.hand == "right"


def _obj(id_: str, x: float, y: float) -> TargetObject:
    return TargetObject(id_, id_, None, x, y)


def test_rank_and_ambiguity() -> None:
    objs = [_obj("a", 0.0, 0.0), _obj("b", 0.1, 0.0), _obj("c", 0.5, 0.5)]
    r = rank(objs, 0.02, 0.0)
    assert [x.obj.id for x in r] == ["a", "b", "c"]
    assert not ambiguous(r, 0.03)
    assert ambiguous(rank(objs, 0.045, 0.0), 0.03)


@settings(max_examples=60)
@given(
    st.floats(min_value=-1, max_value=1),
    st.floats(min_value=-1, max_value=1),
    st.floats(min_value=0.01, max_value=1),
    st.floats(min_value=0.01, max_value=1),
    st.floats(min_value=-0.49, max_value=0.49),
    st.floats(min_value=-0.49, max_value=0.49),
)
def test_a_rectangle_contains_its_inner_points_and_its_centroid_is_its_centre(  # type: ignore[no-untyped-def]
    cx, cy, w, h, fx, fy
) -> None:
    area = Area.of(AreaConfig(id="a", center=(cx, cy), size=(w, h)))
    assert area.contains(cx + fx * w, cy + fy * h)
    assert not area.contains(cx + 0.6 * w, cy)
    gx, gy = centroid(area.corners)
    assert math.isclose(gx, cx, abs_tol=1e-9) and math.isclose(gy, cy, abs_tol=1e-9)


def test_polygon_areas() -> None:
    tri = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]
    assert contains(tri, 0.2, 0.2) and not contains(tri, 0.8, 0.8)
    area = Area.of(AreaConfig(id="t", polygon=tri))
    assert math.isclose(area.center[0], 1 / 3) and math.isclose(area.center[1], 1 / 3)
