"""The web calibrator's click evaluation: 3D corners, residual and warnings, without a browser."""

from __future__ import annotations

import numpy as np

from lab.calibrate_web.clicks import evaluate_clicks
from lab.calibrate_web.frames import colourise_depth
from services.geometry import Intrinsics, project

INTR = Intrinsics(width=640, height=480, fx=500.0, fy=500.0, ppx=319.5, ppy=239.5)
CORNERS = np.array([[-0.4, 0.3, 1.2], [-0.4, -0.3, 1.2], [0.4, -0.3, 1.2], [0.4, 0.3, 1.2]])
DEPTH = np.full((480, 640), 1200, np.uint16)  # a table 1.2 m away, facing the camera


def _clicks(points: np.ndarray) -> list[list[float]]:
    return [[float(u), float(v)] for u, v in project(INTR, points)]


def test_four_good_clicks_make_a_workspace() -> None:
    result = evaluate_clicks(_clicks(CORNERS), DEPTH, 0.001, INTR, "cam0")
    assert result.workspace is not None and result.warnings == []
    assert np.allclose(result.workspace.corners, CORNERS, atol=1e-6)
    out = result.as_json()
    assert out["can_save"] and out["complete"]
    assert out["residual_m"] < 1e-9 and out["angles_deg"] == [90.0] * 4
    assert [c["name"] for c in out["corners"]] == [
        "lower-left",
        "upper-left",
        "upper-right",
        "lower-right",
    ]


def test_a_click_without_depth_is_named() -> None:
    depth = DEPTH.copy()
    u, v = (round(x) for x in project(INTR, CORNERS[1])[0])
    depth[v - 10 : v + 11, u - 10 : u + 11] = 0
    result = evaluate_clicks(_clicks(CORNERS), depth, 0.001, INTR, "cam0")
    assert result.workspace is None
    assert result.corners[1].xyz is None
    assert result.warnings[0].startswith("no valid depth under corner 2 (upper-left)")
    off_image = evaluate_clicks([[-50.0, 10.0]], DEPTH, 0.001, INTR, "cam0")
    assert off_image.corners[0].xyz is None and not off_image.as_json()["complete"]


def test_a_skewed_click_warns_and_a_mirrored_order_is_refused() -> None:
    skewed = CORNERS.copy()
    skewed[2, 0] += 0.08
    result = evaluate_clicks(_clicks(skewed), DEPTH, 0.001, INTR, "cam0")
    assert result.workspace is not None
    assert any(w.startswith("not rectangular") for w in result.warnings)
    mirrored = evaluate_clicks(_clicks(CORNERS[[0, 3, 2, 1]]), DEPTH, 0.001, INTR, "cam0")
    assert mirrored.workspace is None
    assert "cannot be a table" in mirrored.warnings[0]


def test_depth_view_is_black_where_there_is_no_depth() -> None:
    depth = DEPTH.copy()
    depth[:, 320:] += np.arange(320, dtype=np.uint16)[None, :] * 3
    depth[:50, :50] = 0
    rgb = colourise_depth(depth)
    assert rgb.shape == (480, 640, 3)
    assert not rgb[:40, :40].any()
    assert rgb[200, 100].any() and not np.array_equal(rgb[200, 100], rgb[200, 630])
