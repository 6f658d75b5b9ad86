"""onnxruntime sessions for the model backends, and the model-file checks that run before serving.

A pose service with an unusable model must stop at start with a message naming the file and what
was expected, not fail on the first frame: every check here raises BackendError.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from services.pose.backends.base import BackendError
from settings.pose import OnnxRuntimeSettings

log = logging.getLogger(__name__)

#: Short names accepted in `pose.onnx.providers`.
PROVIDER_ALIASES: dict[str, str] = {
    "cpu": "CPUExecutionProvider",
    "cuda": "CUDAExecutionProvider",
    "tensorrt": "TensorrtExecutionProvider",
    "openvino": "OpenVINOExecutionProvider",
    "directml": "DmlExecutionProvider",
    "coreml": "CoreMLExecutionProvider",
}
CPU = "CPUExecutionProvider"

if TYPE_CHECKING:
    import onnxruntime as ort

#: onnxruntime's GraphOptimizationLevel member per setting.
_OPT_LEVELS = {
    "disable": "ORT_DISABLE_ALL",
    "basic": "ORT_ENABLE_BASIC",
    "extended": "ORT_ENABLE_EXTENDED",
    "all": "ORT_ENABLE_ALL",
}


def _ort() -> Any:
    """onnxruntime, imported when a model is first opened: registering a backend is free."""
    import onnxruntime

    return onnxruntime


_DTYPES: dict[str, type[np.generic]] = {
    "tensor(uint8)": np.uint8,
    "tensor(float)": np.float32,
    "tensor(float16)": np.float16,
}


@dataclass(frozen=True, slots=True)
class TensorSpec:
    """What a backend needs of one model input or output: element types, rank, fixed dims.

    `dims` maps an axis to its required size; it is checked against the model only where the
    model declares that axis statically (dynamic axes are checked by the warm-up run).
    """

    dtypes: tuple[str, ...]
    rank: int
    dims: Mapping[int, int] = field(default_factory=dict)
    name: str | None = None

    def describe(self) -> str:
        shape = ", ".join(str(self.dims.get(i, "?")) for i in range(self.rank))
        kinds = " or ".join(d.removeprefix("tensor(").removesuffix(")") for d in self.dtypes)
        named = f"{self.name} " if self.name else ""
        return f"{named}{kinds} [{shape}]"


def _describe_arg(arg: Any) -> str:
    shape = ", ".join(str(d) if isinstance(d, int) else "?" for d in arg.shape)
    kind = str(arg.type).removeprefix("tensor(").removesuffix(")")
    return f"{arg.name} {kind} [{shape}]"


def default_threads() -> int:
    """Cores this process may use (affinity-aware), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def resolve_providers(wanted: Sequence[str], available: Sequence[str] | None = None) -> list[str]:
    """The wanted providers that this onnxruntime build has, in order, CPU always last."""
    have = list(_ort().get_available_providers() if available is None else available)
    out: list[str] = []
    for item in wanted:
        name = PROVIDER_ALIASES.get(item.lower(), item)
        if name not in PROVIDER_ALIASES.values() and not name.endswith("ExecutionProvider"):
            raise BackendError(
                f"unknown onnxruntime provider {item!r} in pose.onnx.providers: use "
                f"{', '.join(PROVIDER_ALIASES)} or a full name such as CUDAExecutionProvider"
            )
        if name in have and name not in out and name != CPU:
            out.append(name)
    out.append(CPU)
    return out


class OnnxModel:
    """One loaded, checked model: `run(feeds)` returns the outputs in the model's order."""

    def __init__(self, session: ort.InferenceSession, path: Path, what: str, threads: int) -> None:
        self.session = session
        self.path = path
        self.what = what
        self.threads = threads
        self.inputs = list(session.get_inputs())
        self.outputs = list(session.get_outputs())
        self.input_names = [i.name for i in self.inputs]
        self.output_names = [o.name for o in self.outputs]
        self.provider = str(session.get_providers()[0])

    def input_dtype(self, index: int = 0) -> type[np.generic]:
        return _DTYPES[str(self.inputs[index].type)]

    def static_dim(self, arg: Any, axis: int) -> int | None:
        d = arg.shape[axis] if axis < len(arg.shape) else None
        return d if isinstance(d, int) and d > 0 else None

    def run(self, feeds: Mapping[str, NDArray[Any]]) -> list[NDArray[Any]]:
        """Outputs as numpy arrays; an onnxruntime failure becomes BackendError naming the file."""
        try:
            out = self.session.run(None, dict(feeds))
        except Exception as exc:  # onnxruntime raises its own pybind exception types
            shapes = {k: tuple(v.shape) for k, v in feeds.items()}
            raise BackendError(
                f"{self.what} model {self.path} failed on inputs {shapes}: {_first_line(exc)}"
            ) from exc
        return [np.asarray(o) for o in out]

    def describe(self) -> str:
        return f"{self.path.name} on {self.provider}, {self.threads} threads"


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0][:300] if text else type(exc).__name__


def open_model(
    path: str | Path,
    what: str,
    inputs: Sequence[TensorSpec],
    outputs: Sequence[TensorSpec],
    onnx: OnnxRuntimeSettings,
    threads: int = 0,
) -> OnnxModel:
    """Load `path` with the configured providers and check its signature against the specs.

    `what` names the model kind in messages ("YOLO-pose", "RTMPose"...).
    """
    p = Path(path).expanduser()
    expected = _expected(inputs, outputs)
    if not p.exists():
        raise BackendError(
            f"{what} model file {p} does not exist (expected an ONNX file with {expected})"
        )
    if not p.is_file() or p.stat().st_size == 0:
        raise BackendError(f"{what} model file {p} is empty or not a file (expected {expected})")
    n_threads = threads or default_threads()
    ort = _ort()
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = n_threads
    opts.inter_op_num_threads = onnx.inter_op_threads
    opts.graph_optimization_level = getattr(
        ort.GraphOptimizationLevel, _OPT_LEVELS[onnx.optimization]
    )
    # Spinning threads answer faster but burn CPU between ops; off helps a crowded host.
    opts.add_session_config_entry("session.intra_op.allow_spinning", "1" if onnx.spin else "0")
    opts.log_severity_level = 3  # onnxruntime's own warnings go to stderr unformatted
    providers = resolve_providers(onnx.providers)
    try:
        session = ort.InferenceSession(str(p), sess_options=opts, providers=providers)
    except Exception as exc:
        raise BackendError(
            f"{what} model file {p} is not a loadable ONNX model ({_first_line(exc)}); "
            f"expected {expected}"
        ) from exc
    model = OnnxModel(session, p, what, n_threads)
    _check_signature(model, inputs, outputs, expected)
    used = session.get_providers()
    if used[0] != providers[0]:
        log.warning("%s: wanted provider %s, running on %s", p.name, providers[0], used[0])
    log.info(
        "%s model %s: provider %s (of %s), %d threads, optimisation %s, spin %s",
        what,
        p,
        used[0],
        ", ".join(providers),
        n_threads,
        onnx.optimization,
        "on" if onnx.spin else "off",
    )
    return model


def _expected(inputs: Sequence[TensorSpec], outputs: Sequence[TensorSpec]) -> str:
    ins = "; ".join(s.describe() for s in inputs)
    outs = "; ".join(s.describe() for s in outputs)
    return f"input {ins} -> output {outs}"


def _check_signature(
    model: OnnxModel, inputs: Sequence[TensorSpec], outputs: Sequence[TensorSpec], expected: str
) -> None:
    got = (
        "input "
        + "; ".join(_describe_arg(a) for a in model.inputs)
        + " -> output "
        + "; ".join(_describe_arg(a) for a in model.outputs)
    )

    def fail(reason: str) -> BackendError:
        return BackendError(
            f"{model.what} model file {model.path} has the wrong signature ({reason}): "
            f"expected {expected}, got {got}"
        )

    for kind, specs, args in (
        ("inputs", inputs, model.inputs),
        ("outputs", outputs, model.outputs),
    ):
        if len(args) != len(specs):
            raise fail(f"{len(args)} {kind}, expected {len(specs)}")
        for spec, arg in zip(specs, args, strict=True):
            if spec.name is not None and arg.name != spec.name:
                raise fail(f"{kind[:-1]} is named {arg.name!r}, expected {spec.name!r}")
            if str(arg.type) not in spec.dtypes:
                raise fail(f"{arg.name} is {arg.type}")
            if len(arg.shape) != spec.rank:
                raise fail(f"{arg.name} has rank {len(arg.shape)}, expected {spec.rank}")
            for axis, size in spec.dims.items():
                dim = model.static_dim(arg, axis)
                if dim is not None and dim != size:
                    raise fail(f"{arg.name} axis {axis} is {dim}, expected {size}")


def check_output_shape(
    model: OnnxModel, out: NDArray[Any], spec: TensorSpec, index: int = 0
) -> None:
    """After a warm-up run: the actual shape must meet the spec (dynamic axes included)."""
    bad = out.ndim != spec.rank or any(
        axis < out.ndim and out.shape[axis] != size for axis, size in spec.dims.items()
    )
    if bad:
        raise BackendError(
            f"{model.what} model file {model.path} produced output {index} of shape "
            f"{list(out.shape)}, expected {spec.describe()}"
        )
