"""deixis's view of the cell as Foxglove messages: scene entities, transforms, images,
calibration, log lines. One function per message type; no Zenoh here."""

from __future__ import annotations

import foxglove.messages as fm

from schemas.camera import CameraInfo, DistortionModel
from services.view.scene import Entity, Rgba, Vec3
from services.view.transforms import Transform

#: deixis's distortion models as ROS / Foxglove name them (RealSense's modified and inverse
#: Brown-Conrady are the 5-coefficient plumb_bob model, as its ROS wrapper publishes them).
DISTORTION = {
    DistortionModel.NONE: "plumb_bob",
    DistortionModel.MODIFIED_BROWN_CONRADY: "plumb_bob",
    DistortionModel.INVERSE_BROWN_CONRADY: "plumb_bob",
    DistortionModel.BROWN_CONRADY: "plumb_bob",
    DistortionModel.KANNALA_BRANDT4: "kannala_brandt",
    DistortionModel.FTHETA: "ftheta",
}


def stamp(t: float) -> fm.Timestamp:
    return fm.Timestamp.from_epoch_secs(t)


def _color(c: Rgba) -> fm.Color:
    return fm.Color(r=c.r, g=c.g, b=c.b, a=c.a)


def _point(p: Vec3) -> fm.Point3:
    return fm.Point3(x=p[0], y=p[1], z=p[2])


def _pose(p: Vec3) -> fm.Pose:
    return fm.Pose(
        position=fm.Vector3(x=p[0], y=p[1], z=p[2]),
        orientation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
    )


def entity(e: Entity, t: float) -> fm.SceneEntity:
    Kind = fm.LinePrimitiveLineType
    return fm.SceneEntity(
        timestamp=stamp(t),
        frame_id=e.frame,
        id=e.id,
        frame_locked=True,
        metadata=[fm.KeyValuePair(key=k, value=v) for k, v in e.metadata.items()],
        lines=[
            fm.LinePrimitive(
                type=Kind.LineLoop if line.loop else Kind.LineStrip,
                thickness=line.thickness_m,
                points=[_point(p) for p in line.points],
                color=_color(line.color),
            )
            for line in e.lines
        ],
        spheres=[
            fm.SpherePrimitive(
                pose=_pose(s.center),
                size=fm.Vector3(x=s.diameter_m, y=s.diameter_m, z=s.diameter_m),
                color=_color(s.color),
            )
            for s in e.spheres
        ],
        cubes=[
            fm.CubePrimitive(
                pose=_pose(b.center),
                size=fm.Vector3(x=b.size[0], y=b.size[1], z=b.size[2]),
                color=_color(b.color),
            )
            for b in e.boxes
        ],
        texts=[
            fm.TextPrimitive(
                pose=_pose(x.position),
                billboard=True,
                font_size=x.size_px,
                scale_invariant=True,
                color=_color(x.color),
                text=x.text,
            )
            for x in e.texts
        ],
        triangles=[
            fm.TriangleListPrimitive(
                points=[_point(p) for p in tri.points], color=_color(tri.color)
            )
            for tri in e.triangles
        ],
    )


def scene_update(entities: list[Entity], t: float) -> fm.SceneUpdate:
    """A whole scene: everything drawn before is deleted first, so what is gone disappears
    (a hand that left, a detection no longer seen) in the same update."""
    return fm.SceneUpdate(
        deletions=[fm.SceneEntityDeletion(timestamp=stamp(t), type=fm.SceneEntityDeletionType.All)],
        entities=[entity(e, t) for e in entities],
    )


def frame_transforms(items: list[Transform], t: float) -> fm.FrameTransforms:
    return fm.FrameTransforms(
        transforms=[
            fm.FrameTransform(
                timestamp=stamp(t),
                parent_frame_id=x.parent,
                child_frame_id=x.child,
                translation=fm.Vector3(x=x.translation[0], y=x.translation[1], z=x.translation[2]),
                rotation=fm.Quaternion(
                    x=x.rotation[0], y=x.rotation[1], z=x.rotation[2], w=x.rotation[3]
                ),
            )
            for x in items
        ]
    )


def calibration(info: CameraInfo, frame_id: str, t: float) -> fm.CameraCalibration:
    """Pinhole intrinsics (K, P) and distortion (D) of the colour stream."""
    k = [info.fx, 0.0, info.ppx, 0.0, info.fy, info.ppy, 0.0, 0.0, 1.0]
    p = [info.fx, 0.0, info.ppx, 0.0, 0.0, info.fy, info.ppy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return fm.CameraCalibration(
        timestamp=stamp(t),
        frame_id=frame_id,
        width=info.width,
        height=info.height,
        distortion_model=DISTORTION[info.model],
        D=list(info.coeffs),
        K=k,
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=p,
    )


def jpeg(data: bytes, frame_id: str, t: float) -> fm.CompressedImage:
    return fm.CompressedImage(timestamp=stamp(t), frame_id=frame_id, data=data, format="jpeg")


def log_line(text: str, source: str, t: float, warning: bool = False) -> fm.Log:
    level = fm.LogLevel.Warning if warning else fm.LogLevel.Info
    return fm.Log(timestamp=stamp(t), level=level, message=text, name=source)
