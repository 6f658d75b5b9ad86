"""The robot's frame as services use it: the base pose in the workplane, and its file.

The file sits beside the workspace file (`CELL.robot.json` beside `CELL.workspace.json`):
``{"format": "deixis.robot/1", "robot": <RobotFrame message>, "calibration": {...}}``. The
`robot` message is what counts (validated, a unit quaternion); `calibration` keeps the point
pairs and how they were taken, for people. A file that is not JSON, has another format or an
invalid frame raises :class:`RobotFrameFileError` with the reason.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import ValidationError

from schemas.base import ROBOT_BASE_FRAME, WORKPLANE_FRAME, Point3
from schemas.robot import RobotFrame, RobotFrameSource
from services.geometry import GeometryError, RigidFit, RigidTransform
from services.workspace.file import write_json_atomically

F64 = NDArray[np.float64]
FORMAT = "deixis.robot/1"
MAX_BYTES = 1_000_000


class RobotFrameFileError(ValueError):
    """A robot-frame file that cannot be used; the message is the reason."""


@dataclass(frozen=True)
class RobotFrameModel:
    """The robot base in the workplane (``p_workplane = R p_base + t``) and how well it fits."""

    base: RigidTransform
    residuals_m: tuple[float, ...]
    labels: tuple[str, ...] = ()
    max_residual_m: float = 0.0
    source: RobotFrameSource = "typed"
    _to_robot: RigidTransform = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_to_robot", self.base.inverse())

    @classmethod
    def from_fit(
        cls,
        fit: RigidFit,
        labels: list[str],
        max_residual_m: float,
        source: RobotFrameSource,
    ) -> RobotFrameModel:
        """From a fit of workplane points onto robot points (``p_robot = R p_wp + t``)."""
        return cls(
            fit.transform.inverse(),
            tuple(float(r) for r in fit.residuals_m),
            tuple(labels),
            max_residual_m,
            source,
        )

    @classmethod
    def from_message(cls, msg: RobotFrame) -> RobotFrameModel:
        base = RigidTransform.from_quaternion(msg.quaternion, msg.translation)
        return cls(base, tuple(msg.residuals_m), tuple(msg.labels), msg.max_residual_m, msg.source)

    @property
    def rms_m(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.residuals_m))))

    def to_robot(self, points_workplane: ArrayLike) -> F64:
        """Workplane points ((3,) or (N, 3)) in the robot base frame, (N, 3)."""
        return self._to_robot.apply(points_workplane)

    def point_robot(self, point: Point3) -> Point3:
        """A workplane Point3 in the robot base frame."""
        if point.frame != WORKPLANE_FRAME:
            raise GeometryError(f"a robot-frame point needs a workplane point, not {point.frame}")
        return Point3.of(ROBOT_BASE_FRAME, self.to_robot(point.as_tuple())[0])

    def to_message(self, stamp: float | None = None) -> RobotFrame:
        t = self.base.translation
        q = self.base.quaternion
        return RobotFrame(
            translation=(float(t[0]), float(t[1]), float(t[2])),
            quaternion=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
            residuals_m=list(self.residuals_m),
            labels=list(self.labels),
            rms_m=self.rms_m,
            max_residual_m=self.max_residual_m,
            source=self.source,
            stamp=time.time() if stamp is None else stamp,
        )

    def same_as(self, other: RobotFrameModel | None) -> bool:
        return (
            other is not None
            and bool(np.allclose(self.base.rotation, other.base.rotation, atol=1e-9))
            and bool(np.allclose(self.base.translation, other.base.translation, atol=1e-9))
        )


def document(model: RobotFrameModel, calibration: dict[str, Any] | None = None) -> dict[str, Any]:
    doc: dict[str, Any] = {"format": FORMAT, "robot": model.to_message().model_dump(mode="json")}
    if calibration:
        doc["calibration"] = calibration
    return doc


def save_robot_frame(
    path: str | Path, model: RobotFrameModel, calibration: dict[str, Any] | None = None
) -> Path:
    """Write atomically, so a watching service never reads half a file."""
    return write_json_atomically(path, document(model, calibration))


def load_robot_frame(path: str | Path) -> RobotFrameModel:
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_BYTES:
            raise RobotFrameFileError(f"{p}: {size} bytes is too large for a robot-frame file")
        data = p.read_bytes()
    except FileNotFoundError as exc:
        raise RobotFrameFileError(f"{p} does not exist") from exc
    except OSError as exc:
        raise RobotFrameFileError(f"{p} cannot be read: {exc}") from exc
    try:
        return parse_robot_frame(data)
    except RobotFrameFileError as exc:
        raise RobotFrameFileError(f"{p}: {exc}") from exc


def parse_robot_frame(data: bytes | str) -> RobotFrameModel:
    try:
        doc = json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RobotFrameFileError(f"malformed: not JSON ({exc})") from exc
    if not isinstance(doc, dict):
        raise RobotFrameFileError("malformed: expected a JSON object")
    fmt = doc.get("format")
    if fmt != FORMAT:
        raise RobotFrameFileError(f"unknown format {fmt!r} (expected {FORMAT!r})")
    try:
        msg = RobotFrame.model_validate(doc.get("robot"))
        return RobotFrameModel.from_message(msg)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(p) for p in first.get("loc", ())) or "robot"
        raise RobotFrameFileError(f"invalid robot frame: {loc}: {first.get('msg')}") from exc
    except GeometryError as exc:
        raise RobotFrameFileError(f"invalid robot frame: {exc}") from exc
