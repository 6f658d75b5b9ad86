"""`deixis pose IMAGE` as a user runs it: the JSON shape of the issue, the HAND-LABELLED arm
positions (tests/helpers/pose_labels.py), the drawing, and clear refusals."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from schemas.pose import BLAZEPOSE33, COCO17
from tests.helpers.paths import DATA
from tests.helpers.pose_graphs import yolo_pose_graph
from tests.helpers.pose_labels import (
    BASKETBALL1_LEFT,
    BASKETBALL_RIGHT_BOX,
    MESSI,
    Labels,
    tolerance,
)
from tests.helpers.processes import last_json_line, run_deixis

pytestmark = pytest.mark.integration


def check_shape(report: dict, names: tuple[str, ...] = COCO17) -> None:  # type: ignore[type-arg]
    assert set(report) == {"people", "inference_ms", "backend"}
    assert isinstance(report["inference_ms"], float) and report["inference_ms"] > 0
    for person in report["people"]:
        assert set(person) == {"score", "bbox", "keypoints"}
        assert isinstance(person["score"], float) and 0 <= person["score"] <= 1
        x0, y0, x1, y1 = person["bbox"]
        assert x0 <= x1 and y0 <= y1
        assert set(person["keypoints"]) <= set(names)
        for u, v, score in person["keypoints"].values():
            assert all(isinstance(x, float | int) for x in (u, v, score)) and 0 <= score <= 1


def check_labels(person: dict, labels: Labels) -> None:  # type: ignore[type-arg]
    for name, (u, v) in labels.items():
        assert name in person["keypoints"], name
        ku, kv, _ = person["keypoints"][name]
        assert math.dist((ku, kv), (u, v)) <= tolerance(name), (name, ku, kv)


def test_pose_json_messi_default_backend_and_movenet(tmp_path: Path) -> None:
    default = run_deixis("pose", str(DATA / "messi5.jpg"), "--json", timeout=60)
    assert default.returncode == 0, default.stderr[-2000:]
    report = last_json_line(default.stdout)
    check_shape(report, BLAZEPOSE33)
    assert report["backend"] == "blazepose"  # the demo cell's backend, as `deixis up` runs it
    out = tmp_path / "vis.png"
    result = run_deixis(
        "pose", str(DATA / "messi5.jpg"), "--json", "--backend", "movenet", "--out", str(out)
    )
    assert result.returncode == 0, result.stderr[-2000:]
    report = last_json_line(result.stdout)
    check_shape(report)
    assert report["backend"] == "movenet"
    (person,) = report["people"]
    check_labels(person, MESSI)
    drawn = cv2.imread(str(out))
    photo = cv2.imread(str(DATA / "messi5.jpg"))
    assert drawn is not None and drawn.shape == photo.shape
    # Skeleton pixels differ from the photo along the arms; the far corner is untouched.
    assert np.abs(drawn.astype(int) - photo).sum() > 1000
    assert (drawn[-5:, :5] == photo[-5:, :5]).all()


def test_pose_json_basketball_two_people() -> None:
    result = run_deixis("pose", str(DATA / "basketball1.png"), "--json", "--backend", "movenet")
    assert result.returncode == 0, result.stderr[-2000:]
    report = last_json_line(result.stdout)
    check_shape(report)
    assert len(report["people"]) == 2
    left = min(report["people"], key=lambda p: p["bbox"][0])
    check_labels(left, BASKETBALL1_LEFT)


def test_pose_json_blazepose_messi_and_basketball(tmp_path: Path) -> None:
    out = tmp_path / "vis.png"
    messi = run_deixis(
        "pose", str(DATA / "messi5.jpg"), "--json", "--backend", "blazepose", "--out", str(out)
    )
    assert messi.returncode == 0, messi.stderr[-2000:]
    report = last_json_line(messi.stdout)
    check_shape(report, BLAZEPOSE33)
    assert report["backend"] == "blazepose"
    (person,) = report["people"]
    check_labels(person, MESSI)
    # The layout's order, hand points included.
    assert list(person["keypoints"]) == [n for n in BLAZEPOSE33 if n in person["keypoints"]]
    assert {"left_index", "right_index", "left_eye", "right_eye"} <= set(person["keypoints"])
    assert cv2.imread(str(out)) is not None
    two = run_deixis("pose", str(DATA / "basketball1.png"), "--json", "--backend", "blazepose")
    assert two.returncode == 0, two.stderr[-2000:]
    report = last_json_line(two.stdout)
    check_shape(report, BLAZEPOSE33)
    assert len(report["people"]) == 2
    left = min(report["people"], key=lambda p: p["bbox"][0])
    right = max(report["people"], key=lambda p: p["bbox"][0])
    check_labels(left, BASKETBALL1_LEFT)
    x0, y0, x1, y1 = BASKETBALL_RIGHT_BOX
    cx, cy = (right["bbox"][0] + right["bbox"][2]) / 2, (right["bbox"][1] + right["bbox"][3]) / 2
    assert x0 <= cx <= x1 and y0 <= cy <= y1
    missing = run_deixis(
        "pose", str(DATA / "messi5.jpg"), "--backend", "blazepose", "--model", str(tmp_path / "x")
    )
    assert missing.returncode == 3 and str(tmp_path / "x") in missing.stderr


def test_pose_cli_other_backend_and_refusals(tmp_path: Path) -> None:
    row = np.zeros(56, np.float32)
    row[:5] = (320, 320, 100, 200, 0.9)
    model = yolo_pose_graph(tmp_path / "user-yolo.onnx", row[None])
    photo = str(DATA / "basketball1.png")
    result = run_deixis("pose", photo, "--json", "--backend", "yolo-pose", "--model", str(model))
    assert result.returncode == 0, result.stderr[-2000:]
    report = last_json_line(result.stdout)
    check_shape(report)
    assert report["backend"] == "yolo-pose"
    assert report["people"][0]["bbox"] == [270.0, 140.0, 370.0, 340.0]

    missing = run_deixis("pose", str(tmp_path / "nobody.jpg"), "--json")
    assert missing.returncode == 2 and "nobody.jpg does not exist" in missing.stderr
    sim = run_deixis("pose", photo, "--backend", "simulated")
    assert sim.returncode == 2 and "cannot read photos" in sim.stderr
    bad = run_deixis("pose", photo, "--model", str(tmp_path / "gone.onnx"))
    assert bad.returncode == 3 and "gone.onnx does not exist" in bad.stderr
