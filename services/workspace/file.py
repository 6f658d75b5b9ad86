"""The workspace file: what a calibrator writes and every service loads, refused with a reason.

A JSON document ``{"format": "deixis.workspace/1", "workspace": <Workspace message>,
"calibration": {...}}``. Only the corners decide the geometry: the plane and the workplane
frame are rebuilt from them on load (the stored ones are there for people and other tools),
so a hand-edited file cannot carry a frame that disagrees with its corners. Corners may be
Point3 objects or plain ``[x, y, z]`` lists; a file that is not JSON, names another camera,
has fewer than 3 usable corners or collinear corners raises :class:`WorkspaceFileError`.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from schemas.base import camera_frame
from services.geometry import GeometryError
from services.workspace.model import WorkspaceModel

FORMAT = "deixis.workspace/1"
#: Size limit: a workspace file is a few kB; anything huge is not one.
MAX_BYTES = 1_000_000


class WorkspaceFileError(ValueError):
    """A workspace file that cannot be used; the message is the reason, for logs and users."""


def document(model: WorkspaceModel, calibration: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON document for a workspace (and how it was calibrated)."""
    doc: dict[str, Any] = {
        "format": FORMAT,
        "workspace": model.to_message().model_dump(mode="json"),
    }
    if calibration:
        doc["calibration"] = calibration
    return doc


def save_workspace(
    path: str | Path, model: WorkspaceModel, calibration: dict[str, Any] | None = None
) -> Path:
    """Write atomically, so a watching service never reads half a file."""
    return write_json_atomically(path, document(model, calibration))


def write_json_atomically(path: str | Path, doc: dict[str, Any]) -> Path:
    """JSON to `path` through a temp file and a rename: a reader sees the old file or the new."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(doc, indent=2) + "\n"
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def load_workspace(path: str | Path, camera_id: str) -> WorkspaceModel:
    """Read and validate a workspace file for ``camera_id``."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_BYTES:
            raise WorkspaceFileError(f"{p}: {size} bytes is too large for a workspace file")
        data = p.read_bytes()
    except FileNotFoundError as exc:
        raise WorkspaceFileError(f"{p} does not exist") from exc
    except OSError as exc:
        raise WorkspaceFileError(f"{p} cannot be read: {exc}") from exc
    try:
        return parse_workspace(data, camera_id)
    except WorkspaceFileError as exc:
        raise WorkspaceFileError(f"{p}: {exc}") from exc


def parse_workspace(data: bytes | str, camera_id: str) -> WorkspaceModel:
    """Validate a workspace document (see the module docstring) into a model."""
    try:
        doc = json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise WorkspaceFileError(f"malformed: not JSON ({exc})") from exc
    if not isinstance(doc, dict):
        raise WorkspaceFileError("malformed: expected a JSON object")
    fmt = doc.get("format", FORMAT)
    if fmt != FORMAT:
        raise WorkspaceFileError(f"unknown format {fmt!r} (expected {FORMAT!r})")
    ws = doc.get("workspace", doc)
    if not isinstance(ws, dict):
        raise WorkspaceFileError("malformed: 'workspace' must be an object")
    cam = ws.get("camera_id", camera_id)
    if cam != camera_id:
        raise WorkspaceFileError(
            f"the workspace is for camera {cam!r}, this is camera {camera_id!r}"
        )
    raw = ws.get("corners")
    if not isinstance(raw, list):
        raise WorkspaceFileError("malformed: 'corners' must be a list of 3 or 4 corners")
    if len(raw) not in (3, 4):
        raise WorkspaceFileError(f"expected 3 or 4 corners, got {len(raw)}")
    corners = [_corner(c, camera_frame(camera_id)) for c in raw]
    usable = [c for c in corners if c is not None]
    if len(usable) < 3:
        bad = [i for i, c in enumerate(corners) if c is None]
        raise WorkspaceFileError(
            f"only {len(usable)} usable corners (need 3): corners {bad} are missing, "
            "not finite or behind the camera"
        )
    points = _complete(corners)
    source = ws.get("source", "file")
    try:
        return WorkspaceModel.from_corners(camera_id, points, str(source))
    except GeometryError as exc:
        raise WorkspaceFileError(f"corners cannot define a table: {exc}") from exc


def _corner(value: Any, frame: str) -> tuple[float, float, float] | None:
    """A usable corner or None; a corner in another frame is an error, not merely unusable."""
    if isinstance(value, dict):
        if "frame" in value and value["frame"] != frame:
            raise WorkspaceFileError(
                f"a corner is in frame {value['frame']!r}: corners must be in {frame!r}"
            )
        xyz: list[Any] = [value.get(k) for k in ("x", "y", "z")]
    elif isinstance(value, list):
        xyz = value
    else:
        return None
    nums = [float(v) for v in xyz if isinstance(v, int | float) and not isinstance(v, bool)]
    if len(xyz) != 3 or len(nums) != 3 or not all(math.isfinite(v) for v in nums):
        return None
    x, y, z = nums
    return (x, y, z) if z > 0.0 else None


def _complete(corners: list[tuple[float, float, float] | None]) -> NDArray[np.float64]:
    """Fill one missing corner of four from the other three (the board is a parallelogram)."""
    if all(c is not None for c in corners):
        return np.array(corners, dtype=np.float64)
    i = next(k for k, c in enumerate(corners) if c is None)
    pts = [np.array(c, dtype=np.float64) if c is not None else None for c in corners]
    prev, nxt, opp = pts[(i - 1) % 4], pts[(i + 1) % 4], pts[(i + 2) % 4]
    assert prev is not None and nxt is not None and opp is not None
    pts[i] = prev + nxt - opp
    return np.array(pts, dtype=np.float64)
