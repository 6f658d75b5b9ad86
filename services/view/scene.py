"""The cell as 3D scene entities: plain dataclasses, built from deixis messages and settings.

Pure (no Zenoh, no Foxglove): `foxglove_out` turns these into SceneUpdate entities one to one,
and the lab's screenshot draws what the server sent, so a unit test of a builder here is a
test of what a viewer sees. Every entity names its frame (`workplane` or `camera:{cam}`);
lengths are metres.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from schemas.base import WORKPLANE_FRAME, Point3, camera_frame
from schemas.camera import CameraInfo
from schemas.interaction import Detection
from schemas.pointer import PointedPoint, TableCovariance
from services.workspace.model import WorkspaceModel
from settings.board import BoardConfig
from settings.snap import AreaConfig

Vec3 = tuple[float, float, float]
#: How a candidate is drawn: nothing running, a task that may select it running, selected.
Highlight = Literal["idle", "candidate", "winner"]


@dataclass(frozen=True, slots=True)
class Rgba:
    r: float
    g: float
    b: float
    a: float = 1.0


@dataclass(frozen=True, slots=True)
class Line:
    """A polyline through `points`; `loop` closes it."""

    points: tuple[Vec3, ...]
    color: Rgba
    thickness_m: float = 0.004
    loop: bool = False


@dataclass(frozen=True, slots=True)
class Sphere:
    center: Vec3
    diameter_m: float
    color: Rgba


@dataclass(frozen=True, slots=True)
class Box:
    center: Vec3
    size: Vec3
    color: Rgba


@dataclass(frozen=True, slots=True)
class Text:
    position: Vec3
    text: str
    color: Rgba
    size_px: float = 14.0


@dataclass(frozen=True, slots=True)
class Triangles:
    """Filled triangles, three points each."""

    points: tuple[Vec3, ...]
    color: Rgba


@dataclass(frozen=True, slots=True)
class Entity:
    """One thing a viewer can show or hide, all of it in one frame."""

    id: str
    frame: str
    lines: tuple[Line, ...] = ()
    spheres: tuple[Sphere, ...] = ()
    boxes: tuple[Box, ...] = ()
    texts: tuple[Text, ...] = ()
    triangles: tuple[Triangles, ...] = ()
    metadata: Mapping[str, str] = field(default_factory=dict)


WHITE = Rgba(1.0, 1.0, 1.0)
TABLE_EDGE = Rgba(0.85, 0.85, 0.85)
TABLE_FILL = Rgba(0.55, 0.6, 0.65, 0.35)
MARKER = Rgba(0.05, 0.05, 0.05)
TARGET = Rgba(0.95, 0.25, 0.25)
CAMERA = Rgba(0.3, 0.9, 0.9)
HAND_COLORS = {"right": Rgba(1.0, 0.55, 0.1), "left": Rgba(0.25, 0.55, 1.0)}


@dataclass(frozen=True, slots=True)
class Highlights:
    """The state of every candidate: `default` for all, `winner` for the commanded one."""

    default: Highlight = "idle"
    winner: str | None = None

    def of(self, target_id: str) -> Highlight:
        return "winner" if target_id == self.winner else self.default


HIGHLIGHT_COLORS: dict[Highlight, Rgba] = {
    "idle": Rgba(0.6, 0.6, 0.6, 0.8),
    "candidate": Rgba(1.0, 0.85, 0.1, 0.9),
    "winner": Rgba(0.15, 0.9, 0.3, 1.0),
}
#: Drawn a hair above the table so lines on it are not hidden by its fill.
LIFT_M = 0.002


def _xyz(p: Sequence[float] | np.ndarray) -> Vec3:
    return (float(p[0]), float(p[1]), float(p[2]))


def _circle(cx: float, cy: float, r: float, z: float = LIFT_M, n: int = 32) -> tuple[Vec3, ...]:
    return tuple(
        (cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n), z)
        for k in range(n)
    )


def table(ws: WorkspaceModel) -> Entity:
    """The workspace polygon on the table (workplane frame), outlined and filled."""
    corners = tuple((float(x), float(y), 0.0) for x, y in ws.polygon_xy)
    fan = tuple(
        p for k in range(1, len(corners) - 1) for p in (corners[0], corners[k], corners[k + 1])
    )
    return Entity(
        "table",
        WORKPLANE_FRAME,
        lines=(Line(tuple((x, y, LIFT_M) for x, y, _ in corners), TABLE_EDGE, 0.006, loop=True),),
        triangles=(Triangles(fan, TABLE_FILL),),
        metadata={"source": ws.source, "camera": ws.camera_id},
    )


def board(cfg: BoardConfig) -> list[Entity]:
    """The printed board's corner markers (black squares, their ids) and target rings."""
    w, h = cfg.width_m, cfg.height_m
    out = []
    for mid, (x, y) in zip(cfg.marker_ids, [(0.0, 0.0), (0.0, h), (w, h), (w, 0.0)], strict=True):
        s = cfg.marker_size_m
        out.append(
            Entity(
                f"board/marker/{mid}",
                WORKPLANE_FRAME,
                boxes=(Box((x, y, LIFT_M), (s, s, 0.002), MARKER),),
                texts=(Text((x, y - s, LIFT_M), str(mid), WHITE, 12.0),),
            )
        )
    for name, (x, y) in cfg.targets.items():
        out.append(
            Entity(
                f"board/target/{name}",
                WORKPLANE_FRAME,
                lines=(Line(_circle(x, y, cfg.ring_radius_m(name)), TARGET, 0.003, loop=True),),
                texts=(Text((x + cfg.ring_radius_m(name), y, LIFT_M), name, TARGET, 12.0),),
            )
        )
    return out


def areas(items: Iterable[AreaConfig], highlight: Highlights) -> list[Entity]:
    """The places a place task may choose (`snap.areas`), outlined, named, coloured by state."""
    out = []
    for a in items:
        state = highlight.of(a.id)
        color = HIGHLIGHT_COLORS[state]
        pts = tuple((float(x), float(y), LIFT_M) for x, y in a.corners())
        cx = sum(p[0] for p in pts) / len(pts)
        cy = sum(p[1] for p in pts) / len(pts)
        out.append(
            Entity(
                f"area/{a.id}",
                WORKPLANE_FRAME,
                lines=(Line(pts, color, 0.004, loop=True),),
                texts=(Text((cx, cy, LIFT_M), a.label(), color, 12.0),),
                metadata={"state": state},
            )
        )
    return out


def objects(items: Iterable[Detection], highlight: Highlights) -> list[Entity]:
    """Detected objects where the detector put them, labelled with class and id."""
    out = []
    for d in items:
        state = highlight.of(d.id)
        color = HIGHLIGHT_COLORS[state]
        p = d.position.as_tuple()
        size = 0.035 if state == "winner" else 0.025
        out.append(
            Entity(
                f"object/{d.id}",
                d.position.frame,
                spheres=(Sphere(p, size, color),),
                texts=(Text((p[0], p[1], p[2] + 0.03), f"{d.class_name} {d.id}", color, 13.0),),
                metadata={"state": state, "score": f"{d.score:.2f}"},
            )
        )
    return out


def frustum(info: CameraInfo, depth_m: float) -> Entity:
    """The camera's field of view from its intrinsics: the optical centre to the image
    corners at `depth_m` along the optical axis (camera frame: x right, y down, z forward)."""
    corners = [(0.0, 0.0), (info.width, 0.0), (info.width, info.height), (0.0, info.height)]
    far = tuple(
        ((u - info.ppx) / info.fx * depth_m, (v - info.ppy) / info.fy * depth_m, depth_m)
        for u, v in corners
    )
    origin: Vec3 = (0.0, 0.0, 0.0)
    edges = tuple(Line((origin, c), CAMERA, 0.003) for c in far)
    return Entity(
        f"camera/{info.camera_id}",
        camera_frame(info.camera_id),
        lines=(*edges, Line(far, CAMERA, 0.003, loop=True)),
        texts=(Text((0.0, -0.03, 0.0), info.camera_id, CAMERA, 13.0),),
        metadata={"source": info.source},
    )


#: The joint each ray model starts from (its far point is the table hit).
RAY_START = {
    "shoulder_wrist": "shoulder",
    "elbow_wrist": "elbow",
    "eye_index": "eye",
    "shoulder_index": "shoulder",
    "blend": "shoulder",
    "shoulder_fingertip": "shoulder",
    "eye_fingertip": "eye",
}


def _joint(p: PointedPoint, name: str) -> Point3 | None:
    value = getattr(p, name)
    return value if isinstance(value, Point3) else None


def ellipse(cov: TableCovariance, center_xy: tuple[float, float], sigmas: float = 2.0) -> Line:
    """The `sigmas`-sigma ellipse of a table covariance around a workplane point."""
    m = np.array([[cov.xx, cov.xy], [cov.xy, cov.yy]], dtype=np.float64)
    values, vectors = np.linalg.eigh(m)
    radii = sigmas * np.sqrt(np.clip(values, 0.0, None))
    pts = []
    for k in range(36):
        a = 2 * math.pi * k / 36
        local = vectors @ (radii * np.array([math.cos(a), math.sin(a)]))
        pts.append((center_xy[0] + float(local[0]), center_xy[1] + float(local[1]), 2 * LIFT_M))
    return Line(tuple(pts), Rgba(1.0, 1.0, 1.0, 0.9), 0.002, loop=True)


def hand(p: PointedPoint, window: Sequence[Vec3]) -> list[Entity]:
    """One hand: the arm (shoulder, elbow, wrist, knuckle), the ray from the model's start
    joint to this frame's hit, the smoothed pointed point, the smoothing window's raw hits
    (camera frame) and the point's uncertainty ellipse on the table (workplane frame)."""
    color = HAND_COLORS[p.hand]
    frame = camera_frame(p.camera_id)
    arm = tuple(
        j.as_tuple()
        for j in (_joint(p, n) for n in ("shoulder", "elbow", "wrist", "index_knuckle"))
        if j is not None
    )
    lines: list[Line] = []
    if len(arm) >= 2:
        lines.append(Line(arm, color, 0.012))
    start = _joint(p, RAY_START.get(p.ray, "shoulder"))
    if start is not None and p.raw_point is not None:
        lines.append(Line((start.as_tuple(), p.raw_point.as_tuple()), color, 0.004))
    spheres = [Sphere(w, 0.012, Rgba(color.r, color.g, color.b, 0.5)) for w in window]
    texts = []
    if p.valid and p.point is not None:
        spheres.append(Sphere(p.point.as_tuple(), 0.03, color))
        where = p.point_workplane
        label = f"{p.hand}" + (f" ({where.x:.2f}, {where.y:.2f}) m" if where else "")
        texts.append(Text(_xyz(np.add(p.point.as_tuple(), (0.0, -0.04, 0.0))), label, color))
    elif arm:
        texts.append(Text(arm[0], f"{p.hand}: {p.reason}", color))
    meta = {"valid": str(p.valid).lower(), "reason": p.reason, "ray": p.ray, "mode": p.mode}
    out = [
        Entity(
            f"hand/{p.hand}",
            frame,
            lines=tuple(lines),
            spheres=tuple(spheres),
            texts=tuple(texts),
            metadata=meta,
        )
    ]
    if p.valid and p.covariance is not None and p.point_workplane is not None:
        c = (p.point_workplane.x, p.point_workplane.y)
        out.append(
            Entity(
                f"hand/{p.hand}/uncertainty",
                WORKPLANE_FRAME,
                lines=(ellipse(p.covariance, c),),
                metadata={"sigmas": "2"},
            )
        )
    return out


def said(text: str, ws: WorkspaceModel | None) -> Entity | None:
    """What the orchestrator said last, written above the table's far edge."""
    if not text:
        return None
    if ws is not None:
        x = float(np.mean(ws.polygon_xy[:, 0]))
        y = float(np.max(ws.polygon_xy[:, 1])) + 0.08
    else:
        x, y = 0.0, 0.0
    return Entity("feedback", WORKPLANE_FRAME, texts=(Text((x, y, 0.05), text, WHITE, 16.0),))
