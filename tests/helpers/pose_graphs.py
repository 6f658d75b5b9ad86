"""Tiny ONNX graphs with the real pose models' signatures, built with the `onnx` helper API.

They let the YOLO-pose and RTMPose decode paths run through real onnxruntime sessions without any
weights: outputs are constants chosen by the test, tied to the input so the graph is a function
of it (and, for YOLO, with candidate confidences taken from the input's maximum, which checks the
0-1 scaling and the grey padding).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
from numpy.typing import NDArray
from onnx import TensorProto, helper, numpy_helper

OPSET = 17


def _save(graph: onnx.GraphProto, path: Path) -> Path:
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def _input_dependent(
    name: str, image: str, constant: NDArray[np.float32], mask: NDArray[np.float32] | None
) -> list[onnx.NodeProto]:
    """Nodes computing `name = constant + mask * max(image)` (mask None: + 0 * max(image))."""
    mask = np.zeros_like(constant) if mask is None else mask
    return [
        helper.make_node("ReduceMax", [image], [f"{name}_max"], keepdims=0),
        helper.make_node("Constant", [], [f"{name}_c"], value=numpy_helper.from_array(constant)),
        helper.make_node("Constant", [], [f"{name}_m"], value=numpy_helper.from_array(mask)),
        helper.make_node("Mul", [f"{name}_m", f"{name}_max"], [f"{name}_scaled"]),
        helper.make_node("Add", [f"{name}_c", f"{name}_scaled"], [name]),
    ]


def yolo_pose_graph(
    path: Path, candidates: NDArray[np.float32], size: int = 640, n: int = 8400
) -> Path:
    """Ultralytics pose export signature: images float32 [1, 3, size, size] -> output0 float32
    [1, 56, n]. `candidates` (k, 56) fill the first k columns; a NaN confidence (column 4) is
    replaced by the input image's maximum value at run time."""
    out = np.zeros((1, 56, n), np.float32)
    mask = np.zeros_like(out)
    for i, row in enumerate(np.asarray(candidates, np.float32)):
        col = row.copy()
        if np.isnan(col[4]):
            mask[0, 4, i] = 1.0
            col[4] = 0.0
        out[0, :, i] = col
    graph = helper.make_graph(
        _input_dependent("output0", "images", out, mask),
        "yolo_pose_stub",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 56, n])],
    )
    return _save(graph, path)


def rtmpose_graph(
    path: Path,
    simcc_x: NDArray[np.float32],
    simcc_y: NDArray[np.float32],
    input_hw: tuple[int, int] = (256, 192),
) -> Path:
    """RTMPose export signature (rtmlib's files): input float32 [1, 3, 256, 192] -> simcc_x
    float32 [1, 17, 384], simcc_y float32 [1, 17, 512] (split ratio 2). The SimCC vectors given
    ((17, Wx), (17, Wy)) are the outputs for any input."""
    h, w = input_hw
    sx = np.asarray(simcc_x, np.float32)[None]
    sy = np.asarray(simcc_y, np.float32)[None]
    nodes = _input_dependent("simcc_x", "input", sx, None) + _input_dependent(
        "simcc_y", "input", sy, None
    )
    graph = helper.make_graph(
        nodes,
        "rtmpose_stub",
        [helper.make_tensor_value_info("input", TensorProto.FLOAT, [1, 3, h, w])],
        [
            helper.make_tensor_value_info("simcc_x", TensorProto.FLOAT, [1, 17, sx.shape[-1]]),
            helper.make_tensor_value_info("simcc_y", TensorProto.FLOAT, [1, 17, sy.shape[-1]]),
        ],
    )
    return _save(graph, path)


def identity_graph(
    path: Path, dtype: int = TensorProto.FLOAT, shape: list[int] | None = None
) -> Path:
    """A valid ONNX model with a signature no pose backend accepts: x -> y, same tensor."""
    dims = shape or [1, 3, 8, 8]
    graph = helper.make_graph(
        [helper.make_node("Identity", ["x"], ["y"])],
        "identity",
        [helper.make_tensor_value_info("x", dtype, dims)],
        [helper.make_tensor_value_info("y", dtype, dims)],
    )
    return _save(graph, path)
