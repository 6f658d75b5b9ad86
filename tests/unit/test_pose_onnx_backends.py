"""YOLO-pose and RTMPose decode paths and the model-file checks, through real onnxruntime
sessions on stub graphs that have the real models' signatures (no weights needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from onnx import TensorProto

from schemas.pose import COCO17, BBox, Person2D
from schemas.sim import SimTruth
from services.pose.backends import BackendError, PoseBackend, make_backend
from services.pose.backends.onnx_session import resolve_providers
from services.pose.backends.rtmpose import RtmPoseBackend
from services.pose.backends.yolo_pose import YoloPoseBackend
from settings import load_settings
from settings.pose import PoseSettings
from tests.helpers.pose_graphs import identity_graph, rtmpose_graph, yolo_pose_graph


def pose_settings(**kw: object) -> PoseSettings:
    return PoseSettings(threads=1, **kw)  # type: ignore[arg-type]


def yolo_candidate(
    cx: float,
    cy: float,
    w: float,
    h: float,
    conf: float,
    keypoints: dict[str, tuple[float, float, float]],
) -> np.ndarray:
    row = np.zeros(56, np.float32)
    row[:5] = (cx, cy, w, h, conf)
    for name, (x, y, s) in keypoints.items():
        i = COCO17.index(name)
        row[5 + 3 * i : 8 + 3 * i] = (x, y, s)
    return row


@pytest.fixture
def yolo_model(tmp_path: Path) -> Path:
    # Candidates in 640x640 letterboxed input pixels. For a 640x480 frame: scale 1, 80 px bars
    # top and bottom, so original = input - (0, 80).
    cands = np.stack(
        [
            yolo_candidate(
                320,
                280,
                100,
                300,
                np.nan,
                {"left_wrist": (300, 200, 0.9), "right_wrist": (340, 210, 0.2)},
            ),
            yolo_candidate(322, 282, 100, 300, 0.3, {"left_wrist": (0, 0, 0.9)}),  # duplicate: NMS
            yolo_candidate(
                100, 300, 60, 200, 0.8, {"nose": (100, 220, 0.95), "left_ankle": (100, 50, 0.9)}
            ),  # in the bar
            yolo_candidate(500, 300, 60, 200, 0.1, {}),  # below the person threshold
        ]
    )
    return yolo_pose_graph(tmp_path / "yolo11n-pose.onnx", cands)


def test_yolo_pose_decodes_nms_and_letterbox(yolo_model: Path) -> None:
    backend = YoloPoseBackend(pose_settings(backend="yolo-pose", model=str(yolo_model)))
    assert backend.input_size(640, 480) == (640, 640)
    white = np.full((480, 640, 3), 255, np.uint8)
    people = backend.infer(white)
    # The first candidate's confidence is max(input) = 1.0 for a white frame.
    assert [p.score for p in people] == pytest.approx([1.0, 0.8])
    first, second = people
    assert (first.bbox.x0, first.bbox.y0, first.bbox.x1, first.bbox.y1) == pytest.approx(
        (270, 50, 370, 350)
    )
    assert set(first.keypoints) == {"left_wrist"}  # right_wrist 0.2 < 0.3
    wrist = first.keypoints["left_wrist"]
    assert (wrist.u, wrist.v, wrist.score) == pytest.approx((300, 120, 0.9))
    assert set(second.keypoints) == {"nose"}  # the ankle decodes into the top bar: dropped
    assert second.keypoints["nose"].v == pytest.approx(140)


def test_yolo_pose_scales_input_to_0_1_with_grey_bars(yolo_model: Path) -> None:
    backend = YoloPoseBackend(pose_settings(backend="yolo-pose", model=str(yolo_model)))
    # A black frame: the input's max is the padding grey 114/255 = 0.447, under 0.5 here.
    black = np.zeros((480, 640, 3), np.uint8)
    strict = YoloPoseBackend(
        pose_settings(backend="yolo-pose", model=str(yolo_model), min_person_score=0.5)
    )
    assert [p.score for p in strict.infer(black)] == pytest.approx([0.8])
    assert [p.score for p in backend.infer(black)] == pytest.approx([0.8, 114 / 255], abs=1e-3)


def test_yolo_pose_needs_a_model_and_the_right_output(tmp_path: Path) -> None:
    with pytest.raises(BackendError, match=r"pose\.model.*AGPL"):
        YoloPoseBackend(pose_settings(backend="yolo-pose"))
    wrong = identity_graph(tmp_path / "wrong.onnx", shape=[1, 3, 640, 640])
    with pytest.raises(BackendError, match=r"wrong\.onnx has the wrong signature") as err:
        YoloPoseBackend(pose_settings(backend="yolo-pose", model=str(wrong)))
    assert "[1, 56, ?]" in str(err.value) and "rank 4" in str(err.value)


def simcc(
    peaks: dict[str, tuple[float, float, float]], w: int = 192, h: int = 256, ratio: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """SimCC vectors with a peak of `score` at input pixel (x, y) for each named keypoint."""
    sx = np.zeros((17, int(w * ratio)), np.float32)
    sy = np.zeros((17, int(h * ratio)), np.float32)
    for name, (x, y, score) in peaks.items():
        k = COCO17.index(name)
        sx[k, round(x * ratio)] = score
        sy[k, round(y * ratio)] = score
    return sx, sy


class FixedDetector(PoseBackend):
    """Stands in for MoveNet: one person box, whatever the image."""

    name = "fixed"

    def infer(self, image: np.ndarray, truth: SimTruth | None = None) -> list[Person2D]:
        return [Person2D(score=0.7, bbox=BBox(x0=100, y0=50, x1=200, y1=250), keypoints={})]


def test_rtmpose_places_simcc_peaks_back_in_original_pixels(tmp_path: Path) -> None:
    sx, sy = simcc(
        {"left_wrist": (96, 128, 0.9), "nose": (0, 0, 0.8), "right_wrist": (40, 40, 0.1)}
    )
    model = rtmpose_graph(tmp_path / "rtmpose-s.onnx", sx, sy)
    backend = RtmPoseBackend(pose_settings(backend="rtmpose", model=str(model)))
    assert backend.input_size(640, 480) == (256, 192)
    backend.detector = FixedDetector()
    (person,) = backend.infer(np.zeros((480, 640, 3), np.uint8))
    # Box (100, 50)-(200, 250), padding 1.25, aspect 0.75 -> window 187.5 x 250 centred at
    # (150, 150): input (96, 128) is the centre, input (0, 0) is (56.25, 25).
    assert person.score == 0.7 and person.bbox.x0 == 100
    assert set(person.keypoints) == {"left_wrist", "nose"}
    lw, nose = person.keypoints["left_wrist"], person.keypoints["nose"]
    assert (lw.u, lw.v, lw.score) == pytest.approx((150, 150, 0.9))
    assert (nose.u, nose.v) == pytest.approx((56.25, 25.0))


def test_rtmpose_default_detector_is_the_bundled_movenet(tmp_path: Path) -> None:
    sx, sy = simcc({})
    model = rtmpose_graph(tmp_path / "rtm.onnx", sx, sy)
    backend = RtmPoseBackend(pose_settings(backend="rtmpose", model=str(model)))
    assert backend.detector.name == "movenet"
    assert "movenet_multipose_lightning.onnx" in backend.describe()
    assert backend.infer(np.zeros((480, 640, 3), np.uint8)) == []  # nobody in a black frame


def test_rtmpose_checks_simcc_lengths_against_input_and_split_ratio(tmp_path: Path) -> None:
    sx, sy = simcc({}, ratio=1.5)  # 288 and 384 bins: not 192 x 2 and 256 x 2
    model = rtmpose_graph(tmp_path / "rtm-bad.onnx", sx, sy)
    with pytest.raises(BackendError, match=r"rtm-bad\.onnx produced output 0 of shape"):
        RtmPoseBackend(pose_settings(backend="rtmpose", model=str(model)))
    with pytest.raises(BackendError, match="needs a model file"):
        RtmPoseBackend(pose_settings(backend="rtmpose"))
    ok = rtmpose_graph(tmp_path / "rtm.onnx", *simcc({}))
    with pytest.raises(BackendError, match="detector_model"):
        RtmPoseBackend(
            pose_settings(backend="rtmpose", model=str(ok), rtmpose={"detector": "yolo-pose"})
        )


@pytest.mark.parametrize("backend", ["movenet", "yolo-pose", "rtmpose", "blazepose"])
def test_missing_corrupt_and_wrong_models_name_the_file(tmp_path: Path, backend: str) -> None:
    missing = tmp_path / "nope.onnx"
    corrupt = tmp_path / "corrupt.onnx"
    corrupt.write_bytes(b"\x08\x07not really protobuf" * 50)
    wrong = identity_graph(tmp_path / "wrong.onnx", TensorProto.UINT8)
    for path, says in (
        (missing, "does not exist"),
        (corrupt, "not a loadable ONNX model"),
        (wrong, "wrong signature"),
    ):
        s = load_settings(overrides=[f"pose.backend={backend}", f"pose.model={path}"], environ={})
        with pytest.raises(BackendError) as err:
            make_backend(s)
        assert str(path) in str(err.value) and says in str(err.value)
        assert "expected" in str(err.value)


def test_unknown_backend_lists_the_choices() -> None:
    s = load_settings(overrides=["pose.backend=openpose"], environ={})
    with pytest.raises(BackendError, match="movenet, yolo-pose, rtmpose"):
        make_backend(s)


def test_providers_resolve_in_order_with_cpu_last() -> None:
    have = ["CUDAExecutionProvider", "CPUExecutionProvider"]
    assert resolve_providers(["cuda", "openvino", "cpu"], have) == [
        "CUDAExecutionProvider",
        "CPUExecutionProvider",
    ]
    assert resolve_providers(["openvino"], ["CPUExecutionProvider"]) == ["CPUExecutionProvider"]
    assert (
        resolve_providers(
            ["OpenVINOExecutionProvider"], ["OpenVINOExecutionProvider", "CPUExecutionProvider"]
        )[0]
        == "OpenVINOExecutionProvider"
    )
    with pytest.raises(BackendError, match="unknown onnxruntime provider 'gpu'"):
        resolve_providers(["gpu"], have)
