"""Intrinsics validation and distortion-model names."""

from __future__ import annotations

import numpy as np
import pytest

from services.geometry import DistortionModel, Intrinsics


@pytest.mark.parametrize(
    ("name", "model"),
    [
        ("plumb_bob", DistortionModel.MODIFIED_BROWN_CONRADY),
        ("equidistant", DistortionModel.KANNALA_BRANDT4),
        ("kannala_brandt4", DistortionModel.KANNALA_BRANDT4),
        ("brown_conrady", DistortionModel.BROWN_CONRADY),
        ("Brown Conrady", DistortionModel.BROWN_CONRADY),
        ("distortion.inverse_brown_conrady", DistortionModel.INVERSE_BROWN_CONRADY),
        ("none", DistortionModel.NONE),
        ("", DistortionModel.NONE),
    ],
)
def test_from_rs_name(name: str, model: DistortionModel) -> None:
    assert DistortionModel.from_rs_name(name) is model


@pytest.mark.parametrize("name", ["rational_polynomial", "fisheye62", "bogus"])
def test_unknown_model_names_raise_instead_of_meaning_none(name: str) -> None:
    with pytest.raises(ValueError, match="unknown distortion model"):
        DistortionModel.from_rs_name(name)


def test_every_pyrealsense2_model_has_the_same_spelling() -> None:
    rs = pytest.importorskip("pyrealsense2")
    names = set(rs.distortion.__members__)
    assert names == {m.value for m in DistortionModel}
    for name, member in rs.distortion.__members__.items():
        assert DistortionModel.from_rs_name(str(member)).value == name


def test_from_camera_info_pads_and_maps() -> None:
    k = [600.0, 0.0, 320.5, 0.0, 601.0, 240.5, 0.0, 0.0, 1.0]
    intr = Intrinsics.from_camera_info(640, 480, k, "equidistant", [0.1, 0.2, 0.3, 0.4])
    assert intr.model is DistortionModel.KANNALA_BRANDT4
    assert intr.coeffs == (0.1, 0.2, 0.3, 0.4, 0.0)
    assert (intr.fx, intr.fy, intr.ppx, intr.ppy) == (600.0, 601.0, 320.5, 240.5)
    np.testing.assert_array_equal(intr.camera_matrix, np.array(k).reshape(3, 3))


def test_from_camera_info_rejects_eight_coefficients() -> None:
    k = [600.0, 0.0, 320.0, 0.0, 600.0, 240.0, 0.0, 0.0, 1.0]
    with pytest.raises(ValueError):
        Intrinsics.from_camera_info(640, 480, k, "plumb_bob", [0.1] * 8)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"width": 0},
        {"fx": 0.0},
        {"fy": -1.0},
        {"ppx": float("nan")},
        {"coeffs": (0.0, 0.0, 0.0, 0.0)},
        {"coeffs": (0.0, 0.0, 0.0, 0.0, float("inf"))},
    ],
)
def test_invalid_intrinsics_raise(kwargs: dict[str, object]) -> None:
    base: dict[str, object] = {
        "width": 640,
        "height": 480,
        "fx": 600.0,
        "fy": 600.0,
        "ppx": 320.0,
        "ppy": 240.0,
        "model": DistortionModel.NONE,
        "coeffs": (0.0, 0.0, 0.0, 0.0, 0.0),
    }
    base.update(kwargs)
    with pytest.raises(ValueError):
        Intrinsics(**base)  # type: ignore[arg-type]


def test_model_accepts_its_string_value() -> None:
    intr = Intrinsics(640, 480, 600.0, 600.0, 320.0, 240.0, "brown_conrady", (0.0,) * 5)  # type: ignore[arg-type]
    assert intr.model is DistortionModel.BROWN_CONRADY
