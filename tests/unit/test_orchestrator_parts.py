"""Pure parts of the orchestrator: commands, the fusion rule, hand-over geometry, the guard."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from schemas.action import Candidate, SelectionResult
from schemas.base import Point3
from schemas.pointer import PointedPoint
from schemas.workspace import Plane, WorkplaneFrame, Workspace
from services.orchestrator.commands import parse_command
from services.orchestrator.fusion_rule import AskAgain, Fused, NeedGesture, fuse
from services.orchestrator.handover import WristTracker, camera_to_workplane, quat_matrix
from services.orchestrator.tasks import unusable
from settings.orchestrator import OrchestratorSettings

WP = "workplane"
COMMANDS = OrchestratorSettings().commands


def p(x: float, y: float) -> Point3:
    return Point3(frame=WP, x=x, y=y, z=0.0)


def test_commands() -> None:
    cases = {
        "pick": "pick",
        "Pick up the small bolt.": "pick",
        "place it there": "place",
        "put it on the left": "place",
        "give me the screwdriver": "give",
        "could you hand me the bolt": "give",
    }
    for text, task in cases.items():
        cmd = parse_command(text, COMMANDS)
        assert cmd is not None and cmd.task == task, text
    assert parse_command("the small bolt", COMMANDS) is None
    assert parse_command("", COMMANDS) is None


def sel(kind: str, target: str, x: float | None, y: float | None, **kw: object) -> SelectionResult:
    fields: dict[str, object] = {
        "strategy": kw.pop("strategy", "speech-object"),
        "kind": kind,
        "target_id": target,
        "target_name": target.replace("_", " "),
        "position": None if x is None or y is None else p(x, y),
        "stamp": 100.0,
    }
    fields.update(kw)
    return SelectionResult.model_validate(fields)


def gesture(target: str, x: float, y: float, gx: float, gy: float, **kw: object) -> SelectionResult:
    return sel("object", target, x, y, strategy="gesture-pick", gesture_point=p(gx, gy), **kw)


BOLTS = [
    Candidate(id="bolt_a", name="small bolt", group="small_bolt", position=p(0.30, 0.30)),
    Candidate(id="bolt_b", name="small bolt", group="small_bolt", position=p(0.38, 0.30)),
]


def test_a_group_from_speech_is_resolved_by_the_gesture() -> None:
    group = sel("group", "bolt", None, None, candidates=BOLTS, group_members=["bolt_a", "bolt_b"])
    g = gesture("screwdriver", 0.34, 0.36, 0.37, 0.315, ambiguous=True)
    d = fuse(group, g, 0.08)
    assert isinstance(d, Fused) and d.result.target_id == "bolt_b"
    assert d.used == ["speech-object", "gesture-pick"] and d.result.strategy == "fusion"
    assert not d.result.ambiguous


def test_speech_and_gesture_that_disagree_ask_again() -> None:
    d = fuse(
        sel("object", "screwdriver", 0.56, 0.40), gesture("bolt_a", 0.30, 0.30, 0.30, 0.30), 0.08
    )
    assert isinstance(d, AskAgain) and "I heard the screwdriver but you pointed at" in d.text
    agree = fuse(
        sel("object", "bolt_a", 0.30, 0.30), gesture("bolt_b", 0.38, 0.30, 0.33, 0.30), 0.08
    )
    assert isinstance(agree, Fused) and agree.result.target_id == "bolt_a"


def test_one_answer_alone() -> None:
    assert isinstance(fuse(None, None, 0.08), AskAgain)
    g = gesture("bolt_a", 0.30, 0.30, 0.31, 0.30)
    assert isinstance(fuse(None, g, 0.08), Fused)
    amb = gesture("bolt_a", 0.30, 0.30, 0.34, 0.30, ambiguous=True, candidates=BOLTS)
    d = fuse(None, amb, 0.08)
    assert isinstance(d, AskAgain) and "bolt_a" in d.text and "bolt_b" in d.text
    group = sel("group", "small_bolt", None, None, candidates=BOLTS)
    assert isinstance(fuse(group, None, 0.08), NeedGesture)
    assert isinstance(fuse(sel("object", "bolt_a", 0.3, 0.3), None, 0.08), Fused)


def test_the_guard_never_lets_ambiguous_group_or_stale_selections_through() -> None:
    ok = gesture("bolt_a", 0.3, 0.3, 0.3, 0.3, evidence_stamp=100.0)
    assert unusable(ok, 100.5, 2.0) is None
    assert "ambiguous" in str(unusable(ok.model_copy(update={"ambiguous": True}), 100.5, 2.0))
    assert "group" in str(unusable(sel("group", "g", None, None), 100.5, 2.0))
    assert "stale" in str(unusable(ok, 103.0, 2.0))


quat = st.tuples(*(st.floats(-1, 1) for _ in range(4))).filter(
    lambda q: sum(v * v for v in q) > 0.1
)


@given(
    quat,
    st.tuples(*(st.floats(-2, 2) for _ in range(3))),
    st.tuples(*(st.floats(-2, 2) for _ in range(3))),
)
def test_camera_to_workplane_inverts_the_frame_pose(q, origin, local) -> None:  # type: ignore[no-untyped-def]
    n = math.sqrt(sum(v * v for v in q))
    qn = tuple(v / n for v in q)
    r = quat_matrix(qn)  # type: ignore[arg-type]
    cam = tuple(origin[i] + sum(r[i][j] * local[j] for j in range(3)) for i in range(3))
    ws = _workspace(qn, origin)  # type: ignore[arg-type]
    back = camera_to_workplane(ws, cam)  # type: ignore[arg-type]
    assert all(math.isclose(a, b, abs_tol=1e-6) for a, b in zip(back, local, strict=True))


def _workspace(
    q: tuple[float, float, float, float], origin: tuple[float, float, float]
) -> Workspace:
    c = "camera:cam0"
    corners = [
        Point3(frame=c, x=0, y=0, z=1),
        Point3(frame=c, x=0, y=1, z=1),
        Point3(frame=c, x=1, y=1, z=1),
    ]
    return Workspace(
        camera_id="cam0",
        corners=corners,
        plane=Plane(frame=c, normal=(0, 0, -1), d=1.0, residual_m=0.0),
        frame=WorkplaneFrame(parent=c, origin=origin, quaternion=q),
        stamp=1.0,
    )


def test_the_raised_fresh_wrist_is_the_hand_over_point() -> None:
    ws = _workspace((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    tracker = WristTracker()

    def wrist(hand: str, z: float, stamp: float) -> PointedPoint:
        return PointedPoint(
            camera_id="cam0",
            hand=hand,  # type: ignore[arg-type]
            valid=False,
            reason="ray away",
            wrist=Point3(frame="camera:cam0", x=0.4, y=0.7, z=z),
            frame_seq=1,
            frame_stamp=stamp,
            stamp=stamp,
        )

    tracker.add(wrist("left", -0.1, 10.0))
    tracker.add(wrist("right", 0.25, 10.0))
    assert tracker.hand_position(ws, 10.2, 1.0) == ("right", (0.4, 0.7, 0.25))
    assert tracker.hand_position(ws, 10.2, 1.0, "left") == ("left", (0.4, 0.7, -0.1))
    assert tracker.hand_position(ws, 12.0, 1.0) is None
