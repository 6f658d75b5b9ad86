"""What the view knows of the cell, fed message by message, and the scene built from it.

Pure (no Zenoh, no Foxglove): the service shell hands every validated message to a
`ViewState` as it arrives (cheap: a few assignments), and the scene timer asks for a
`Snapshot` and its entities at `view.scene_hz`, so the work of drawing is paid at the viewer's
rate, never the pipeline's.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

from schemas.action import GoalFeedback, GoalState, GoalStatusArray, TaskFeedback
from schemas.base import Hand
from schemas.camera import CameraInfo
from schemas.codec import DecodeError
from schemas.interaction import Detection, Detections, RobotCommand
from schemas.pointer import PointedPoint
from services.view import scene
from services.view.scene import Entity, Highlights, Vec3
from services.workspace.model import WorkspaceModel
from services.workspace.robot_frame import RobotFrameModel
from settings import Settings

#: A hand whose last point is older than this is gone from the scene.
HAND_STALE_S = 1.0
#: Detections older than this are gone (snap's own `stale_s` is 1 s).
DETECTIONS_STALE_S = 2.0
#: Tasks that choose among objects, and the one that chooses an area.
OBJECT_TASKS = frozenset({"pick", "give"})
AREA_TASKS = frozenset({"place"})
LIVE = frozenset({GoalState.ACCEPTED, GoalState.EXECUTING, GoalState.CANCELING})


@dataclass
class HandTrack:
    last: PointedPoint
    received: float
    window: deque[Vec3]


@dataclass(frozen=True)
class Winner:
    target_id: str
    action: str
    until: float


class Tasks:
    """Which orchestrator tasks run now (from its goal status array and feedback), and the
    target it commanded last (a RobotCommand), highlighted for `hold_s`."""

    def __init__(self, hold_s: float) -> None:
        self.hold_s = hold_s
        self.kind: dict[str, str] = {}  # goal id -> task name, from its feedback
        self.live: set[str] = set()
        self.winner: Winner | None = None

    def status(self, msg: GoalStatusArray) -> None:
        self.live = {s.goal_id for s in msg.statuses if s.status in LIVE}
        for gid in [g for g in self.kind if g not in self.live]:
            if not any(s.goal_id == gid for s in msg.statuses):
                del self.kind[gid]  # forgotten by the server too

    def feedback(self, msg: GoalFeedback) -> None:
        """A task's feedback names its task; raises DecodeError when it is not a TaskFeedback."""
        try:
            fb = TaskFeedback.model_validate(msg.feedback)
        except ValueError as exc:
            raise DecodeError("wrong_schema", f"feedback is not a TaskFeedback: {exc}") from exc
        if fb.task is not None:
            self.kind[msg.goal_id] = fb.task
        self.live.add(msg.goal_id)

    def command(self, msg: RobotCommand, now: float) -> None:
        self.winner = Winner(msg.target_id, msg.action, now + self.hold_s)

    def running(self) -> set[str]:
        return {self.kind[g] for g in self.live if g in self.kind}

    def highlight(self, now: float) -> tuple[Highlights, Highlights]:
        """(objects, areas): candidates while a task that may choose them runs; the
        commanded target is the winner for `hold_s`."""
        running = self.running()
        w = self.winner if self.winner is not None and now <= self.winner.until else None
        objects = Highlights("candidate" if running & OBJECT_TASKS else "idle")
        areas = Highlights("candidate" if running & AREA_TASKS else "idle")
        if w is not None and w.action in AREA_TASKS:
            areas = Highlights(areas.default, w.target_id)
        elif w is not None:
            objects = Highlights(objects.default, w.target_id)
        return objects, areas


@dataclass(frozen=True)
class Snapshot:
    """Everything one scene update is built from, at time `now`."""

    now: float
    workspace: WorkspaceModel | None
    info: CameraInfo | None
    hands: Mapping[Hand, tuple[PointedPoint, tuple[Vec3, ...]]]
    detections: tuple[Detection, ...]
    object_states: Highlights
    area_states: Highlights
    said: str
    running: frozenset[str] = field(default_factory=frozenset)
    robot: RobotFrameModel | None = None


class ViewState:
    """The latest of every input; `snapshot(now)` freezes it for one scene update."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.window = settings.pointer.window
        self.workspace: WorkspaceModel | None = None
        self.info: CameraInfo | None = None
        self.hands: dict[Hand, HandTrack] = {}
        self.detections: Detections | None = None
        self.detections_received = 0.0
        self.tasks = Tasks(settings.view.winner_hold_s)
        self.said = ""
        self.robot: RobotFrameModel | None = None

    def point(self, p: PointedPoint, received: float) -> None:
        """Every point of a hand, in order: the last `pointer.window` raw hits are the window
        the pointer smoothed over."""
        track = self.hands.get(p.hand)
        if track is None:
            track = HandTrack(p, received, deque(maxlen=self.window))
            self.hands[p.hand] = track
        track.last, track.received = p, received
        if p.raw_point is not None:
            track.window.append(p.raw_point.as_tuple())
        else:
            track.window.clear()  # no hit this frame: the pointer's window restarts

    def detected(self, d: Detections, received: float) -> None:
        self.detections, self.detections_received = d, received

    def snapshot(self, now: float) -> Snapshot:
        hands = {
            h: (t.last, tuple(t.window))
            for h, t in sorted(self.hands.items())
            if now - t.received <= HAND_STALE_S
        }
        fresh = self.detections is not None and now - self.detections_received <= (
            DETECTIONS_STALE_S
        )
        objects, areas = self.tasks.highlight(now)
        return Snapshot(
            now=now,
            workspace=self.workspace,
            info=self.info,
            hands=hands,
            detections=tuple(self.detections.objects) if fresh and self.detections else (),
            object_states=objects,
            area_states=areas,
            said=self.said,
            running=frozenset(self.tasks.running()),
            robot=self.robot,
        )


def build_scene(snap: Snapshot, settings: Settings) -> list[Entity]:
    """Every entity of one scene update: table, board, areas, objects, camera, hands, words."""
    out: list[Entity] = []
    if snap.workspace is not None:
        out.append(scene.table(snap.workspace))
        out += scene.board(settings.workspace.board)
    out += scene.areas(settings.snap.areas, snap.area_states)
    out += scene.objects(snap.detections, snap.object_states)
    if snap.info is not None:
        out.append(scene.frustum(snap.info, settings.view.frustum_depth_m))
    for point, window in snap.hands.values():
        out += scene.hand(point, window)
    words = scene.said(snap.said, snap.workspace)
    if words is not None:
        out.append(words)
    return out
