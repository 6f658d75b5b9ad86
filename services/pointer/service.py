"""The pointer service: People2D + the exact frame they came from -> PointedPoint per hand."""

from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from schemas import keys
from schemas.base import ROBOT_BASE_FRAME, WORKPLANE_FRAME, Hand, Point3, camera_frame
from schemas.camera import Frame
from schemas.pointer import PointedPoint, PointingConfirmation, PointingReset, TableCovariance
from schemas.pose import People2D, Person2D
from services.geometry import GeometryError, Intrinsics, workplane_to_camera
from services.geometry.intrinsics import intrinsics_of
from services.pointer.annotate import draw_projection
from services.pointer.correction import CorrectionError, PointingCorrection, load_correction
from services.pointer.locate import HandHit, locate_hands
from services.pointer.online import OnlineCorrection, OnlineParams
from services.pointer.operator import OperatorContinuity, OperatorSelector, shoulders_centre
from services.pointer.reference import ReferenceWorkspace, locate_hands_reference
from services.pointer.smoothing import MovingAverage, OneEuro, Passthrough, PointFilter
from services.pointer.uncertainty import NoiseModel, hit_covariance, total_covariance
from services.runtime.bridge import Policy
from services.runtime.images import ImageError, color_array, depth_array, encode_jpeg
from services.runtime.meters import Window
from services.runtime.node import Node, Publisher
from services.runtime.pairing import SeqRing
from services.workspace.live import LiveWorkspace
from services.workspace.model import WorkspaceModel
from services.workspace.robot_frame import RobotFrameModel
from services.workspace.robot_live import LiveRobotFrame
from services.workspace.startup import initial_workspace
from settings import Settings, SettingsError
from settings.pointer import PointerSettings

if TYPE_CHECKING:  # imported when used: it needs the ros2 extra's xxhash
    from services.pointer.ros_points import RosPoints

log = logging.getLogger(__name__)

FRAME_WAIT_S = 0.1


def make_filter(p: PointerSettings, mode: str = "deixis") -> PointFilter:
    if mode == "reference":  # the published tool: always its moving average
        return MovingAverage(p.reference.window, p.reference.max_misses)
    if p.filter == "moving_average":
        return MovingAverage(p.window, p.max_misses)
    if p.filter == "one_euro":
        e = p.one_euro
        return OneEuro(e.min_cutoff_hz, e.beta, e.d_cutoff_hz, p.max_misses, p.window)
    return Passthrough()


class _FrameDecoded:
    """A frame's arrays, decoded once when the frame arrives."""

    __slots__ = ("depth", "frame", "intr")

    def __init__(self, frame: Frame, depth: NDArray[np.uint16], intr: Intrinsics) -> None:
        self.frame = frame
        self.depth = depth
        self.intr = intr


class Pointer:
    """The per-frame work, separated from the Zenoh wiring so it can be driven in tests.

    Every mode of `pointer.modes` runs on the same frame and the same chosen person; each has
    its own smoothing per hand. The first mode is the primary one (projection, plain keys).
    """

    def __init__(self, settings: Settings, workspace: WorkspaceModel) -> None:
        self.settings = settings
        self.p = settings.pointer
        self.modes: list[str] = list(self.p.modes)
        self.primary = self.modes[0]
        self.selector = OperatorSelector(self.p.operator, self.p.track_id)
        self.correction: PointingCorrection | None = None
        if self.p.correction_file:
            try:
                self.correction = load_correction(self.p.correction_file)
            except CorrectionError as exc:
                raise SettingsError(str(exc)) from exc
            log.info(
                "pointer: deixis mode corrected per hand (%s) from %s",
                ", ".join(sorted(self.correction.hands)),
                self.p.correction_file,
            )
        self.online = _online(self.p)
        oc = self.p.online_correction
        self.continuity = (
            OperatorContinuity(oc.same_operator_m, oc.same_operator_gap_s)
            if oc.reset_on_new_operator
            else None
        )
        #: The robot base in the workplane, once known: points then carry `point_robot` too.
        self.robot_frame: RobotFrameModel | None = None
        self.set_workspace(workspace)

    def set_robot_frame(self, robot_frame: RobotFrameModel) -> None:
        """A new robot frame: only the robot-frame copy of each point changes, so no reset."""
        self.robot_frame = robot_frame

    def set_workspace(self, workspace: WorkspaceModel) -> None:
        """A new table: smoothing windows hold points on the old plane, so they start over."""
        self.workspace = workspace
        self.reference: ReferenceWorkspace | None = None
        self.reference_problem = ""
        if "reference" in self.modes:
            try:
                self.reference = ReferenceWorkspace.from_corners(workspace.corners)
            except GeometryError as exc:
                self.reference_problem = str(exc)
                log.warning("pointer: reference mode cannot run: %s", exc)
        self.filters: dict[tuple[str, str], PointFilter] = {
            (m, h): make_filter(self.p, m) for m in self.modes for h in self.p.hands
        }
        self.last_hits: dict[str, HandHit] = {}
        self.last_smoothed: dict[str, NDArray[np.float64] | None] = {}
        # deixis mode: each hand's last hit's own (one frame) covariance, kept through misses.
        self.frame_covs: dict[str, NDArray[np.float64] | None] = {}

    def _hits(
        self, mode: str, person: Person2D | None, decoded: _FrameDecoded
    ) -> dict[str, HandHit]:
        hands: list[str] = list(self.p.hands)
        if person is None:
            return {h: HandHit(h, "no operator") for h in hands}
        frame = decoded.frame
        if mode == "reference":
            if self.reference is None:
                return {h: HandHit(h, self.reference_problem) for h in hands}
            return locate_hands_reference(
                person,
                hands,
                decoded.depth,
                frame.info.depth_scale,
                decoded.intr,
                self.reference,
                self.p.reference.min_keypoint_score,
            )
        return locate_hands(
            person,
            hands,
            decoded.depth,
            frame.info.depth_scale,
            decoded.intr,
            self.workspace,
            self.p.min_keypoint_score,
            self.p.depth_window,
            self.p.joint_depth_m.as_map(),
            self.p.ray,
            self.p.max_wrist_below_plane_m,
            self.p.measure_every_ray,
        )

    def _covariance(
        self, mode: str, hit: HandHit, filt: PointFilter, intr: Intrinsics
    ) -> TableCovariance | None:
        """The smoothed point's table covariance (services/pointer/uncertainty.py). deixis:
        keypoint and depth noise through the ray, the window's spread and the bias prior;
        reference: the window's spread and the bias prior (no noise model of its own). None
        when the geometry gives none that is finite and positive semi-definite (a degenerate
        camera model or ray, found by the deep fuzz run): the point goes out without one."""
        u = self.p.uncertainty
        if mode == "deixis" and hit.point is not None:
            noise = NoiseModel(
                u.keypoint_sigma_px.as_map(), u.depth_subpixel, u.baseline_m, u.joint_depth_sigma_m
            )
            ws = self.workspace
            joint_depth = self.p.joint_depth_m.as_map()
            self.frame_covs[hit.hand] = hit_covariance(
                hit.ray, hit.observed, intr, ws.plane, ws.frame, joint_depth, noise
            )
        frame_cov = self.frame_covs.get(hit.hand) if mode == "deixis" else None
        held = filt.held()
        hits_xy = self.workspace.to_workplane(np.stack(held))[:, :2] if held else np.zeros((0, 2))
        if mode == "deixis":  # the table maps stretch the noise and the window too
            for matrix in self._table_maps(hit.hand):
                hits_xy = hits_xy @ matrix[:, :2].T + matrix[:, 2] if len(hits_xy) else hits_xy
                a = matrix[:, :2]
                frame_cov = None if frame_cov is None else a @ frame_cov @ a.T
        c = total_covariance(frame_cov, hits_xy, u.bias_sigma_m)
        if not np.all(np.isfinite(c)):
            return None
        try:
            return TableCovariance(xx=float(c[0, 0]), xy=float(c[0, 1]), yy=float(c[1, 1]))
        except ValueError:  # not positive semi-definite beyond the model's tolerance
            return None

    def _table_maps(self, hand: str) -> list[NDArray[np.float64]]:
        """The hand's table maps in the order `_corrected` applies them (file, then online)."""
        maps = []
        corr = None if self.correction is None else self.correction.for_hand(hand)
        if corr is not None:
            maps.append(corr.matrix)
        online = None if self.online is None else self.online.for_hand(hand)
        if online is not None and online.pairs > 0:
            maps.append(online.map.matrix)
        return maps

    def _corrected(self, hand: str, point: NDArray[np.float64]) -> tuple[NDArray[np.float64], str]:
        """The hand's table maps applied in the workplane (the file's first, the online one
        after it), back on the plane in camera frame; and the suffix that says which."""
        corr = None if self.correction is None else self.correction.for_hand(hand)
        online = self.online is not None and self.online.applies(hand)
        if corr is None and not online:
            return point, ""
        xy = self.workspace.to_workplane(point)[0, :2]
        suffix = ""
        if corr is not None:
            xy, suffix = corr.apply(xy)[0], "+correction"
        if online:
            assert self.online is not None
            xy, suffix = self.online.apply(hand, xy)[0], suffix + "+online"
        on_plane: NDArray[np.float64] = workplane_to_camera(
            self.workspace.frame, np.array([xy[0], xy[1], 0.0])
        )[0]
        return on_plane, suffix

    def confirm(self, c: PointingConfirmation) -> tuple[str, str] | None:
        """Learn from a confirmed selection; (kind, detail) when it cannot be used."""
        oc = self.p.online_correction
        if self.online is None:
            return "online_correction_off", "pointer.online_correction.enabled is false"
        if c.camera_id != self.settings.camera.id:
            return "wrong_camera", f"confirmation for camera {c.camera_id!r}"
        if c.hand not in self.p.hands:
            return "wrong_hand", f"confirmation for the {c.hand} hand, not in pointer.hands"
        if c.source not in oc.sources:
            return "source_off", f"source {c.source!r} not in pointer.online_correction.sources"
        if c.track_id is not None and self.online.operator not in (None, self._identity(c)):
            return "other_operator", (
                f"confirmation for track {c.track_id}, the operator is {self.online.operator}"
            )
        g, t = c.gesture_point, c.target
        try:
            new = self.online.confirm(c.hand, (g.x, g.y), (t.x, t.y))
        except ValueError as exc:  # on no table, a miss no pointing makes: learned nothing
            return "implausible", str(exc)
        m = new.matrix
        pairs = self.online.hands[c.hand].pairs
        log.info(
            "pointer: online correction %s hand from %s (pair %d): offset (%+.1f, %+.1f) cm, "
            "linear [[%.3f, %.3f], [%.3f, %.3f]]; this miss (%+.1f, %+.1f) cm",
            c.hand,
            c.source,
            pairs,
            m[0, 2] * 100,
            m[1, 2] * 100,
            m[0, 0],
            m[0, 1],
            m[1, 0],
            m[1, 1],
            (t.x - g.x) * 100,
            (t.y - g.y) * 100,
        )
        return None

    def _identity(self, c: PointingConfirmation) -> int | None:
        """The operator a confirmation's track belongs to (one person over re-found tracks)."""
        if c.track_id is None or self.continuity is None:
            return c.track_id
        return self.continuity.identity_of(c.track_id)

    def reset_online(self, r: PointingReset) -> tuple[str, str] | None:
        if self.online is None:
            return "online_correction_off", "pointer.online_correction.enabled is false"
        if r.camera_id != self.settings.camera.id:
            return "wrong_camera", f"reset for camera {r.camera_id!r}"
        self.online.reset(r.hand)
        log.info("pointer: online correction of %s reset (%s)", r.hand or "both hands", r.reason)
        return None

    def process(self, people: People2D, decoded: _FrameDecoded) -> list[PointedPoint]:
        """One PointedPoint per mode and hand, primary mode first."""
        frame = decoded.frame
        cam = frame.camera_id
        cam_frame = camera_frame(cam)
        person = self.selector.choose(
            people.people, decoded.depth, frame.info.depth_scale, self.p.min_keypoint_score
        )
        if self.online is not None and person is not None and self.continuity is not None:
            where = shoulders_centre(
                person,
                decoded.intr,
                decoded.depth,
                frame.info.depth_scale,
                self.p.min_keypoint_score,
                self.p.depth_window,
            )
            operator = self.continuity.observe(person.track_id, where, frame.stamp)
            if self.online.observe_operator(operator):
                log.info("pointer: new operator (track %s): online correction reset", operator)
        out = []
        now = time.time()
        for mode in self.modes:
            hits = self._hits(mode, person, decoded)
            for hand in self.p.hands:
                hit = hits[hand]
                filt = self.filters[(mode, hand)]
                smoothed = filt.update(hit.point, frame.stamp)
                applied = ""
                if mode == "deixis" and smoothed is not None:
                    smoothed, applied = self._corrected(hand, smoothed)
                if smoothed is not None and not np.all(np.isfinite(smoothed)):
                    # Never expected (each input is checked); a point no one can use is not
                    # published as one, and the pointer goes on.
                    log.error("pointer: %s %s point is not finite: %s", mode, hand, smoothed)
                    smoothed, hit = None, replace(hit, reason="non_finite")
                if mode == self.primary:
                    self.last_smoothed[hand] = smoothed
                valid = smoothed is not None
                cov = self._covariance(mode, hit, filt, decoded.intr) if valid else None
                on_table = None if smoothed is None else self.workspace.to_workplane(smoothed)[0]
                robot = self.robot_frame
                reason = "ok" if valid else hit.reason if hit.reason != "ok" else "filling filter"
                out.append(
                    PointedPoint(
                        camera_id=cam,
                        hand=hand,
                        valid=valid,
                        reason=reason,
                        point=None if smoothed is None else Point3.of(cam_frame, smoothed),
                        point_workplane=(
                            None if on_table is None else Point3.of(WORKPLANE_FRAME, on_table)
                        ),
                        point_robot=(
                            None
                            if on_table is None or robot is None
                            else Point3.of(ROBOT_BASE_FRAME, robot.to_robot(on_table)[0])
                        ),
                        raw_point=None if hit.point is None else Point3.of(cam_frame, hit.point),
                        shoulder=(
                            None if hit.shoulder is None else Point3.of(cam_frame, hit.shoulder)
                        ),
                        elbow=None if hit.elbow is None else Point3.of(cam_frame, hit.elbow),
                        wrist=None if hit.wrist is None else Point3.of(cam_frame, hit.wrist),
                        index_knuckle=(
                            None
                            if hit.index_knuckle is None
                            else Point3.of(cam_frame, hit.index_knuckle)
                        ),
                        eye=None if hit.eye is None else Point3.of(cam_frame, hit.eye),
                        eyes=None if hit.eyes is None else Point3.of(cam_frame, hit.eyes),
                        fingertip=(
                            None if hit.fingertip is None else Point3.of(cam_frame, hit.fingertip)
                        ),
                        track_id=None if person is None else person.track_id,
                        frame_seq=frame.seq,
                        frame_stamp=frame.stamp,
                        stamp=now,
                        filter=filt.name + applied,
                        mode=mode,
                        ray=self.p.ray if mode == "deixis" else "shoulder_wrist",
                        covariance=cov,
                        bias_sigma_m=None if cov is None else self.p.uncertainty.bias_sigma_m,
                    )
                )
            if mode == self.primary:
                self.last_hits = hits
        return out


def _online(p: PointerSettings) -> OnlineCorrection | None:
    oc = p.online_correction
    if not oc.enabled:
        return None
    params = OnlineParams(
        oc.forgetting,
        oc.ridge_m2,
        oc.min_affine_pairs,
        oc.max_offset_m,
        oc.max_scale,
        oc.max_rotation_deg,
        oc.local_bandwidth_m,
        oc.local_prior,
        oc.max_local_m,
    )
    log.info("pointer: online correction on (forgetting %g), from %s", oc.forgetting, oc.sources)
    return OnlineCorrection(params, tuple(p.hands))


async def _confirmations(node: Node, pointer: Pointer) -> None:
    """Confirmed selections and resets, in order (FIFO: each one is a pair to learn)."""
    s = node.settings
    confirm = node.subscribe(keys.pointer_confirm(s.cell, s.camera.id), PointingConfirmation)
    reset = node.subscribe(keys.pointer_confirm_reset(s.cell, s.camera.id), PointingReset)

    async def resets() -> None:
        async for item in reset:
            bad = pointer.reset_online(item.msg)
            if bad is not None:
                node.reject_kind(item.key, *bad)

    task = asyncio.create_task(resets())
    try:
        async for item in confirm:
            bad = pointer.confirm(item.msg)
            if bad is not None:
                node.reject_kind(item.key, *bad)
                continue
            node.metrics["confirmations"] = node.metrics.get("confirmations", 0.0) + 1.0
    finally:
        task.cancel()


async def main(node: Node) -> None:
    s = node.settings
    cam = s.camera.id
    frame_key = keys.camera_frame(s.cell, cam)
    frames: SeqRing[_FrameDecoded] = SeqRing(s.pointer.frame_ring)
    hand_pubs = {h: node.publisher(keys.pointer_hand(s.cell, cam, h)) for h in s.pointer.hands}
    mode_pubs: dict[tuple[str, Hand], Publisher] = {
        (m, h): node.publisher(keys.pointer_hand_mode(s.cell, cam, h, m))
        for m in s.pointer.modes
        for h in s.pointer.hands
    }
    projection_pub = node.publisher(keys.pointer_projection(s.cell, cam))
    ros = _ros_points(node)
    # Inputs first: waiting for a workspace is waiting for input, as waiting for frames is, so
    # the service is up (and counts bad input) while it waits; the status says which it has.
    collector = asyncio.create_task(_collect_frames(node, frame_key, cam, frames))
    people_sub = node.subscribe(keys.pose_people(s.cell, cam), People2D, Policy.LATEST)
    workspace_task: asyncio.Task[None] | None = None
    robot_task: asyncio.Task[None] | None = None
    confirm_task: asyncio.Task[None] | None = None
    work_ms = Window()
    rate = node.rate_meter("fps")
    last_projection = 0.0
    period = 1.0 / s.pointer.projection_fps if s.pointer.projection_fps > 0 else None
    try:
        node.ready()
        node.metrics.update(workspace=0.0)
        pointer = Pointer(s, await initial_workspace(node))
        node.metrics.update(workspace=1.0)
        live = LiveWorkspace(
            node, pointer.workspace, s.workspace.file, s.workspace.watch_s, pointer.set_workspace
        )
        workspace_task = asyncio.create_task(live.run())
        robot = LiveRobotFrame(node, s.robot.file, s.robot.watch_s, pointer.set_robot_frame)
        robot_task = asyncio.create_task(robot.run())
        if pointer.online is not None:
            confirm_task = asyncio.create_task(_confirmations(node, pointer))
        async for item in people_sub:
            people = item.msg
            if people.camera_id != cam:
                node.reject_kind(item.key, "wrong_camera", f"People2D of {people.camera_id!r}")
                continue
            decoded = frames.get(people.frame_seq) or await frames.wait_for(
                people.frame_seq, FRAME_WAIT_S
            )
            if decoded is None:
                # Never pair with another frame: a missing frame means no point this time.
                node.counters.dropped["unpaired_people"] += 1
                continue
            if (people.width, people.height) != (
                decoded.frame.info.width,
                decoded.frame.info.height,
            ):
                node.reject_kind(item.key, "size_mismatch", "People2D size differs from its frame")
                continue
            t0 = time.perf_counter()
            for msg in pointer.process(people, decoded):
                mode_pubs[(msg.mode, msg.hand)].put(msg)
                if msg.mode == pointer.primary:
                    hand_pubs[msg.hand].put(msg)
                    if ros is not None:
                        _publish_ros(node, ros, msg)
            work_ms.add((time.perf_counter() - t0) * 1000.0)
            rate.tick()
            node.metrics.update(
                pointer_ms_p50=work_ms.percentile(50),
                pointer_ms_p99=work_ms.percentile(99),
                latency_ms=(time.time() - decoded.frame.stamp) * 1000.0,
            )
            now = time.monotonic()
            if period is not None and now - last_projection >= period:
                last_projection = now
                _publish_projection(pointer, decoded, projection_pub, s.pointer.projection_quality)
    finally:
        collector.cancel()
        for task in (workspace_task, robot_task, confirm_task):
            if task is not None:
                task.cancel()
        if ros is not None:
            ros.close()


def ros_points_class() -> type[RosPoints]:
    """`RosPoints`, imported when used: it needs the ros2 extra (xxhash). Without it, a
    SettingsError that says what to install or set (the service then exits 2)."""
    try:
        from services.pointer.ros_points import RosPoints
    except ImportError as exc:
        raise SettingsError(
            f"pointer: the cell runs ros2 with ros2.points_from = 'pointer', which needs the "
            f"ros2 extra ({exc.name} is not installed): pip install 'deixis[ros2]', or set "
            "ros2.points_from = 'node'"
        ) from exc
    return RosPoints


def _ros_points(node: Node) -> RosPoints | None:
    """The pointer as a ROS 2 node when the cell runs ros2 (and leaves the points to it)."""
    if not node.settings.pointer_publishes_ros2:
        return None
    ros = ros_points_class()(node.session, node.settings)
    log.info("pointed points also on ROS 2 as node %s", ros.graph.name.name)
    return ros


def _publish_ros(node: Node, ros: RosPoints, msg: PointedPoint) -> None:
    try:
        for key in ros.publish(msg):
            node.count_published(key)
    except ValueError as exc:  # a stamp ROS time cannot hold: this point only, not the service
        node.reject_kind(keys.pointer_hand(node.cell, msg.camera_id, msg.hand), "not_ros", str(exc))


def _publish_projection(
    pointer: Pointer, decoded: _FrameDecoded, pub: object, quality: int
) -> None:
    try:
        rgb = color_array(decoded.frame.color)
    except ImageError:
        return
    img = draw_projection(
        rgb, decoded.intr, pointer.workspace, pointer.last_hits, pointer.last_smoothed
    )
    pub.put_raw(encode_jpeg(img, quality), "image/jpeg")  # type: ignore[attr-defined]


async def _collect_frames(node: Node, key: str, cam: str, ring: SeqRing[_FrameDecoded]) -> None:
    """Decode every frame once; reject the unusable ones (no depth, all-zero depth, bad size)."""
    intr_cache: dict[tuple[object, ...], Intrinsics] = {}
    sub = node.subscribe(key, Frame, Policy.FIFO, maxsize=node.settings.pointer.frame_ring)
    async for item in sub:
        frame = item.msg
        if frame.camera_id != cam:
            node.reject_kind(item.key, "wrong_camera", f"frame of {frame.camera_id!r}")
            continue
        if frame.depth is None:
            node.reject_kind(item.key, "no_depth", "the pointer needs aligned depth")
            continue
        try:
            depth = depth_array(frame.depth)
        except ImageError as exc:
            node.reject_kind(item.key, exc.kind, exc.detail)
            continue
        if not depth.any():
            node.reject_kind(item.key, "all_zero_depth", f"frame {frame.seq} has no valid depth")
            continue
        i = frame.info  # the intrinsics rarely change: key on their numbers, not a JSON dump
        cache_key = (i.width, i.height, i.fx, i.fy, i.ppx, i.ppy, i.model, i.coeffs)
        intr = intr_cache.get(cache_key)
        if intr is None:
            try:
                intr = intrinsics_of(frame.info)
            except ValueError as exc:
                node.reject_kind(item.key, "invalid", f"intrinsics: {exc}")
                continue
            intr_cache.clear()
            intr_cache[cache_key] = intr
        ring.put(frame.seq, _FrameDecoded(frame, depth, intr))
