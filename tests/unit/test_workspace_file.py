"""The workspace file: round trip, and every kind of bad file refused with its reason."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.geometry import quat_from_axis_angle, quat_to_matrix
from services.workspace.file import (
    FORMAT,
    WorkspaceFileError,
    load_workspace,
    parse_workspace,
    save_workspace,
)
from services.workspace.model import WorkspaceModel

# A table 1.2 m below a camera looking straight down, reference corner order.
CORNERS = np.array([[-0.4, 0.3, 1.2], [-0.4, -0.3, 1.2], [0.4, -0.3, 1.2], [0.4, 0.3, 1.2]])


def _doc(corners: list[object], camera_id: str = "cam0", **extra: object) -> str:
    return json.dumps(
        {"format": FORMAT, "workspace": {"camera_id": camera_id, "corners": corners, **extra}}
    )


def test_save_then_load_gives_the_same_workspace(tmp_path: Path) -> None:
    model = WorkspaceModel.from_corners("cam0", CORNERS, "aruco")
    path = save_workspace(tmp_path / "sub" / "ws.json", model, {"method": "test"})
    loaded = load_workspace(path, "cam0")
    assert np.allclose(loaded.corners, CORNERS)
    assert loaded.source == "aruco"
    assert np.allclose(loaded.frame.rotation, model.frame.rotation)
    doc = json.loads(path.read_text())
    assert doc["format"] == FORMAT and doc["calibration"] == {"method": "test"}
    assert doc["workspace"]["frame"]["quaternion"] == pytest.approx(list(model.frame.quaternion))
    assert not list(tmp_path.glob("sub/.ws.json.*"))  # no temp file left behind


def test_plain_lists_and_three_corners_are_accepted() -> None:
    model = parse_workspace(_doc(CORNERS.tolist()), "cam0")
    assert np.allclose(model.corners, CORNERS)
    three = parse_workspace(_doc(CORNERS[:3].tolist()), "cam0")
    assert np.allclose(three.corners[3], CORNERS[3])  # completed to a parallelogram


def test_one_unusable_corner_of_four_is_completed() -> None:
    corners: list[object] = CORNERS.tolist()
    corners[0] = None
    model = parse_workspace(_doc(corners), "cam0")
    assert np.allclose(model.corners[0], CORNERS[0])


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        ("{not json", "malformed: not JSON"),
        ("[1, 2]", "malformed: expected a JSON object"),
        (json.dumps({"format": "other/9", "workspace": {}}), "unknown format"),
        (_doc(CORNERS.tolist(), camera_id="cam1"), "for camera 'cam1'"),
        (json.dumps({"workspace": {"camera_id": "cam0"}}), "'corners' must be a list"),
        (_doc(CORNERS[:2].tolist()), "expected 3 or 4 corners, got 2"),
        (_doc([None, None, *CORNERS[2:].tolist()]), "only 2 usable corners (need 3)"),
        (_doc([[0, 0, float("nan")], "x", *CORNERS[2:].tolist()]), "only 2 usable corners"),
        (_doc([[0, 0, -1.0], [0, 0, 0.0], *CORNERS[2:].tolist()]), "only 2 usable corners"),
        (_doc([[0, 0, 1.0], [0.1, 0, 1.0], [0.2, 0, 1.0], [0.3, 0, 1.0]]), "collinear"),
        (_doc([{"frame": "workplane", "x": 0, "y": 0, "z": 1}, *CORNERS[1:].tolist()]), "frame"),
        (_doc(CORNERS[[0, 3, 2, 1]].tolist()), "lower-left, upper-left"),  # mirrored order
    ],
)
def test_bad_files_are_refused_with_the_reason(data: str, reason: str) -> None:
    with pytest.raises(WorkspaceFileError, match=None) as info:
        parse_workspace(data, "cam0")
    assert reason in str(info.value), str(info.value)


def test_missing_and_unreadable_files_name_the_path(tmp_path: Path) -> None:
    with pytest.raises(WorkspaceFileError, match="does not exist"):
        load_workspace(tmp_path / "nope.json", "cam0")
    bad = tmp_path / "bad.json"
    bad.write_text("{", encoding="utf-8")
    with pytest.raises(WorkspaceFileError, match=str(bad)):
        load_workspace(bad, "cam0")


@settings(max_examples=40, deadline=None)
@given(
    axis=st.tuples(*[st.floats(-1, 1) for _ in range(3)]).filter(
        lambda a: sum(x * x for x in a) > 0.1
    ),
    angle=st.floats(-0.6, 0.6),
    shift=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(0.0, 1.0)),
)
def test_any_placed_rectangle_round_trips(
    axis: tuple[float, float, float], angle: float, shift: tuple[float, float, float]
) -> None:
    rot = quat_to_matrix(quat_from_axis_angle(np.array(axis), angle))
    corners = (CORNERS - CORNERS.mean(axis=0)) @ rot.T + CORNERS.mean(axis=0) + np.array(shift)
    model = WorkspaceModel.from_corners("cam0", corners)
    again = parse_workspace(
        json.dumps({"workspace": model.to_message().model_dump(mode="json")}), "cam0"
    )
    assert np.allclose(again.corners, corners)
    assert np.allclose(again.frame.rotation, model.frame.rotation, atol=1e-9)
