"""The simulated work cell: the camera service's default source of RGB-D frames plus truth.

``SimulatedCell(config).render(seq)`` is deterministic and random-access: frame ``seq`` is at
t = seq / fps and depends only on (config, image size, fps, seq).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from schemas.base import WORKPLANE_FRAME, Point3, camera_frame
from schemas.pose import COCO17, Keypoint2D
from schemas.sim import GesturePhase, SimTruth
from services.sim.operator import BystanderModel, OperatorModel, PersonPose
from services.sim.render import CellRenderer, RenderOutput
from services.sim.scene import (
    CameraIntrinsics,
    board_corners_camera,
    intrinsics_for,
    objects_camera,
    plane_camera,
    project,
    ray_plane_hit,
    targets_camera,
    transform,
    world_to_camera,
)
from settings.base import Hand
from settings.sim import SimConfig

F64 = NDArray[np.float64]

#: Joints published in the truth besides COCO-17.
EXTRA_JOINTS = ("left_index_tip", "right_index_tip", "neck", "pelvis", "head_top")

#: Keypoints published in the truth besides COCO-17, named as BlazePose names them: the index
#: fingertips as rendered (services.sim.hand), the points an eye->fingertip ray uses.
FINGERTIPS = ("left_index", "right_index")

#: How far (m) the rendered surface may lie in front of a joint centre before the joint counts
#: as occluded: joints sit inside the body, so the visible surface is always somewhat nearer.
#: A fingertip is the centre of the finger's end, a few millimetres under its skin.
DEFAULT_OCCLUSION_TOLERANCE_M = 0.10
OCCLUSION_TOLERANCE_M = {
    "left_hip": 0.17,
    "right_hip": 0.17,
    "left_knee": 0.1,
    "right_knee": 0.1,
    "left_index": 0.03,
    "right_index": 0.03,
}


@dataclass(frozen=True)
class SimTruthData:
    """What really happened in a frame, camera frame (metres) and pixels."""

    joints_camera: dict[str, F64]
    keypoints: dict[str, tuple[float, float]]
    visible: dict[str, bool]
    hand: Hand | None
    phase: GesturePhase
    gesture_index: int
    aimed_target: str | None
    aimed_point_camera: F64 | None
    aimed_point_workplane: F64 | None
    ray_hit_camera: F64 | None
    ray_hit_workplane: F64 | None
    t: float
    bystander_keypoints: dict[str, tuple[float, float]] | None = None
    bystander_visible: dict[str, bool] | None = None
    #: The operator's rendered index fingertips (`FINGERTIPS`), pixels, and their visibility
    #: (the wire form's `fingertips`, their visibility in its `visible`).
    fingertips: dict[str, tuple[float, float]] | None = None
    fingertips_visible: dict[str, bool] | None = None

    def to_message(self, camera_id: str, frame_seq: int, stamp: float) -> SimTruth:
        """The wire form (``schemas.sim.SimTruth``) of this truth for one camera's frame."""
        frame = camera_frame(camera_id)

        def point(p: F64 | None, name: str = frame) -> Point3 | None:
            return None if p is None else Point3.of(name, p)

        bystanders = []
        if self.bystander_keypoints is not None:
            vis = self.bystander_visible or {}
            bystanders.append(
                {
                    k: Keypoint2D(u=u, v=v, score=1.0)
                    for k, (u, v) in self.bystander_keypoints.items()
                    if vis.get(k, False)
                }
            )
        return SimTruth(
            camera_id=camera_id,
            frame_seq=frame_seq,
            stamp=stamp,
            joints={k: Point3.of(frame, v) for k, v in self.joints_camera.items()},
            keypoints={k: Keypoint2D(u=u, v=v, score=1.0) for k, (u, v) in self.keypoints.items()},
            fingertips={
                k: Keypoint2D(u=u, v=v, score=1.0) for k, (u, v) in (self.fingertips or {}).items()
            },
            visible={**self.visible, **(self.fingertips_visible or {})},
            hand=self.hand,
            phase=self.phase,
            gesture_index=self.gesture_index,
            aimed_target=self.aimed_target,
            aimed_point=point(self.aimed_point_camera),
            ray_hit=point(self.ray_hit_camera),
            aimed_point_workplane=point(self.aimed_point_workplane, WORKPLANE_FRAME),
            bystanders=bystanders,
        )


@dataclass(frozen=True)
class SimFrame:
    """One simulated capture: RGB colour, aligned z16 depth and the truth behind them."""

    seq: int
    color: NDArray[np.uint8]
    depth: NDArray[np.uint16]
    truth: SimTruthData


class SimulatedCell:
    """A simulated RGB-D camera watching an operator point at a target board."""

    def __init__(
        self, config: SimConfig, width: int = 640, height: int = 480, fps: float = 30.0
    ) -> None:
        if fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        self.config = config
        self.fps = float(fps)
        self._intr = intrinsics_for(config, width, height)
        self._w2c = world_to_camera(config)
        self.operator = OperatorModel(config)
        self.bystander = (
            BystanderModel(config.bystander, -config.table.height_m)
            if config.bystander.enabled
            else None
        )
        self._renderer = CellRenderer(config, self._intr)
        self._plane = plane_camera(config)

    # --- calibration --------------------------------------------------------------------

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """fx, fy, ppx, ppy, distortion model name and its 5 coefficients (rs2 style)."""
        return self._intr

    @property
    def depth_scale(self) -> float:
        """Metres per depth unit."""
        return self.config.camera.depth_scale

    @property
    def width(self) -> int:
        return self._intr.width

    @property
    def height(self) -> int:
        return self._intr.height

    @property
    def world_to_camera(self) -> F64:
        """4x4 workplane -> camera transform."""
        return self._w2c.copy()

    @property
    def plane(self) -> tuple[F64, float]:
        """Table plane n . x + d = 0 in the camera frame, unit n toward the camera."""
        n, d = self._plane
        return n.copy(), d

    def corners_camera(self) -> F64:
        """Marker centres 100-103 (lower-left, upper-left, upper-right, lower-right), camera."""
        return board_corners_camera(self.config)

    def targets_camera(self) -> dict[str, F64]:
        """The numbered board targets, camera frame."""
        return targets_camera(self.config)

    def objects_camera(self) -> dict[str, F64]:
        """Object footprint centres, camera frame."""
        return objects_camera(self.config)

    # --- frames -------------------------------------------------------------------------

    def time_of(self, seq: int) -> float:
        return seq / self.fps

    def render(self, seq: int) -> SimFrame:
        """Frame ``seq`` (t = seq / fps): colour, depth and truth; same seq, same frame."""
        if seq < 0:
            raise ValueError(f"seq must be >= 0, got {seq}")
        t = self.time_of(seq)
        pose = self.operator.pose_at(t)
        people = [pose]
        by_pose = self.bystander.pose_at(t) if self.bystander is not None else None
        if by_pose is not None:
            people.append(by_pose)
        out = self._renderer.render(seq, people)
        joints = {k: transform(self._w2c, v) for k, v in pose.joints.items()}
        keypoints, visible = self._keypoints(joints, out)
        tips = {
            f"{side}_index": transform(self._w2c, pose.hands[side].index_tip)
            for side in ("left", "right")
        }
        fingertips, fingertips_visible = self._keypoints(tips, out, FINGERTIPS)
        published = {k: joints[k] for k in (*COCO17, *EXTRA_JOINTS)}
        aimed_cam = aimed_wp = hit_cam = hit_wp = None
        if pose.aimed_point is not None:
            aimed_wp = pose.aimed_point.copy()
            aimed_cam = transform(self._w2c, aimed_wp)
        if pose.hand is not None:
            n, d = self._plane
            hit_cam = ray_plane_hit(
                joints[f"{pose.hand}_shoulder"], joints[f"{pose.hand}_wrist"], n, d
            )
            if hit_cam is not None:
                hit_wp = ray_plane_hit(
                    pose.joints[f"{pose.hand}_shoulder"],
                    pose.joints[f"{pose.hand}_wrist"],
                    np.array([0.0, 0.0, 1.0]),
                    0.0,
                )
        by_kp = by_vis = None
        if by_pose is not None:
            bj = {k: transform(self._w2c, v) for k, v in by_pose.joints.items()}
            by_kp, by_vis = self._keypoints(bj, out)
        truth = SimTruthData(
            joints_camera=published,
            keypoints=keypoints,
            visible=visible,
            hand=pose.hand,
            phase=pose.phase,
            gesture_index=pose.gesture_index,
            aimed_target=pose.aimed_target,
            aimed_point_camera=aimed_cam,
            aimed_point_workplane=aimed_wp,
            ray_hit_camera=hit_cam,
            ray_hit_workplane=hit_wp,
            t=t,
            bystander_keypoints=by_kp,
            bystander_visible=by_vis,
            fingertips=fingertips,
            fingertips_visible=fingertips_visible,
        )
        return SimFrame(seq, out.color, out.depth, truth)

    def pose_at(self, t: float) -> PersonPose:
        """The operator's world-frame pose at time t (no rendering)."""
        return self.operator.pose_at(t)

    def _keypoints(
        self, joints: dict[str, F64], out: RenderOutput, names: tuple[str, ...] = COCO17
    ) -> tuple[dict[str, tuple[float, float]], dict[str, bool]]:
        """Pixels of camera-frame points (COCO-17 joints by default) and whether each is in
        view and unoccluded."""
        kp: dict[str, tuple[float, float]] = {}
        vis: dict[str, bool] = {}
        w, h = self._intr.width, self._intr.height
        pts = np.array([joints[name] for name in names])
        ahead = pts[:, 2] > 0.05
        uv = np.full((len(names), 2), np.nan)
        if np.any(ahead):
            uv[ahead] = project(self._intr, pts[ahead])
        for i, name in enumerate(names):
            if not ahead[i]:
                vis[name] = False
                continue
            u, v = float(uv[i, 0]), float(uv[i, 1])
            kp[name] = (u, v)
            ui, vi = round(u), round(v)
            inside = 0 <= ui < w and 0 <= vi < h
            tol = OCCLUSION_TOLERANCE_M.get(name, DEFAULT_OCCLUSION_TOLERANCE_M)
            vis[name] = bool(inside and out.z_at(ui, vi) >= pts[i, 2] - tol)
        return kp, vis
