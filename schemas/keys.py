"""Key expressions of the public contract, built by functions so no service pastes strings.

Prefix `deixis/{cell}`; ids are single chunks without wildcards or separators.
"""

from __future__ import annotations

import re

from schemas.base import Hand

ROOT = "deixis"
_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")


class KeyError_(ValueError):
    """An id that cannot be a key chunk."""


def chunk(value: str, what: str = "id") -> str:
    """Check that `value` is one safe key chunk (letters, digits, `_ . -`)."""
    if not _CHUNK.match(value):
        raise KeyError_(
            f"{what} {value!r} cannot be used in a key expression: "
            "use letters, digits, '_', '.' or '-' only"
        )
    return value


def cell_prefix(cell: str) -> str:
    return f"{ROOT}/{chunk(cell, 'cell name')}"


def camera_frame(cell: str, cam: str) -> str:
    return f"{cell_prefix(cell)}/camera/{chunk(cam, 'camera id')}/frame"


def camera_info(cell: str, cam: str) -> str:
    return f"{cell_prefix(cell)}/camera/{chunk(cam, 'camera id')}/info"


def sim_truth(cell: str, cam: str) -> str:
    return f"{cell_prefix(cell)}/sim/{chunk(cam, 'camera id')}/truth"


def pose_people(cell: str, cam: str) -> str:
    return f"{cell_prefix(cell)}/pose/{chunk(cam, 'camera id')}/people"


def pointer_hand(cell: str, cam: str, hand: Hand) -> str:
    if hand not in ("left", "right"):
        raise KeyError_(f"hand must be left or right, got {hand!r}")
    return f"{cell_prefix(cell)}/pointer/{chunk(cam, 'camera id')}/{hand}"


def pointer_hand_mode(cell: str, cam: str, hand: Hand, mode: str) -> str:
    """One algorithm's stream of a hand (`pointer.modes`); `pointer/{cam}/{hand}/**` gets all."""
    return f"{pointer_hand(cell, cam, hand)}/{chunk(mode, 'pointer mode')}"


def pointer_hands(cell: str, cam: str) -> list[str]:
    """The two hand keys of a camera (`pointer/{cam}/*` would also match the projection)."""
    return [pointer_hand(cell, cam, "left"), pointer_hand(cell, cam, "right")]


def pointer_projection(cell: str, cam: str) -> str:
    return f"{cell_prefix(cell)}/pointer/{chunk(cam, 'camera id')}/projection"


def pointer_confirm(cell: str, cam: str) -> str:
    """PointingConfirmation: a confirmed selection for the pointer's online correction."""
    return f"{cell_prefix(cell)}/pointer/{chunk(cam, 'camera id')}/confirm"


def pointer_confirm_reset(cell: str, cam: str) -> str:
    """PointingReset: forget the online correction (per operator, or on demand)."""
    return f"{pointer_confirm(cell, cam)}/reset"


def workspace(cell: str) -> str:
    return f"{cell_prefix(cell)}/workspace"


def detections(cell: str) -> str:
    return f"{cell_prefix(cell)}/detections"


def transcript(cell: str) -> str:
    return f"{cell_prefix(cell)}/speech/transcript"


def snap_action(cell: str, strategy: str, variant: str | None = None) -> str:
    """Action prefix of a strategy server; `_action/...` keys hang below it.

    A `variant` (a second snap instance, e.g. one fed by the reference pointer mode) serves
    under `snap/{variant}/{strategy}` so both can run in one cell.
    """
    if variant:
        return f"{cell_prefix(cell)}/snap/{chunk(variant, 'snap variant')}/{chunk(strategy, 'strategy')}"
    return f"{cell_prefix(cell)}/snap/{chunk(strategy, 'strategy')}"


def orchestrator_action(cell: str) -> str:
    return f"{cell_prefix(cell)}/orchestrator"


def action_key(prefix: str, part: str) -> str:
    """`{prefix}/_action/{part}` with part one of the protocol's five."""
    if part not in ("send_goal", "cancel_goal", "get_result", "feedback", "status"):
        raise KeyError_(f"unknown action key part {part!r}")
    return f"{prefix}/_action/{part}"


def action_alive(prefix: str, instance: str) -> str:
    """Liveliness token of the action server on `prefix`: its goals are LOST when it vanishes."""
    return f"{prefix}/_action/alive/{chunk(instance, 'instance')}"


def robot_command(cell: str) -> str:
    return f"{cell_prefix(cell)}/robot/command"


def robot_frame(cell: str) -> str:
    """RobotFrame: the robot base's pose in the workplane; queryable too."""
    return f"{cell_prefix(cell)}/robot/frame"


def robot_tcp(cell: str) -> str:
    """TcpPose: the robot's tool tip in its base frame, from its driver (or the sim)."""
    return f"{cell_prefix(cell)}/robot/tcp"


def feedback_say(cell: str) -> str:
    return f"{cell_prefix(cell)}/feedback/say"


def status(cell: str, service: str) -> str:
    return f"{cell_prefix(cell)}/status/{chunk(service, 'service')}"


def status_all(cell: str) -> str:
    return f"{cell_prefix(cell)}/status/*"


def alive(cell: str, service: str, instance: str) -> str:
    """Liveliness token of one running service instance."""
    return f"{cell_prefix(cell)}/@alive/{chunk(service, 'service')}/{chunk(instance, 'instance')}"


def alive_all(cell: str, service: str = "*") -> str:
    svc = service if service == "*" else chunk(service, "service")
    return f"{cell_prefix(cell)}/@alive/{svc}/*"


#: The table the README shows: (key pattern, message, notes).
KEY_TABLE: tuple[tuple[str, str, str], ...] = (
    (
        "deixis/{cell}/camera/{cam}/frame",
        "Frame",
        "colour + aligned depth + intrinsics, seq, stamp",
    ),
    ("deixis/{cell}/camera/{cam}/info", "CameraInfo", "also a queryable for late joiners"),
    (
        "deixis/{cell}/sim/{cam}/truth",
        "SimTruth",
        "simulation only: joints, keypoints, aimed target",
    ),
    ("deixis/{cell}/pose/{cam}/people", "People2D", "all persons, named keypoints, track ids"),
    ("deixis/{cell}/pointer/{cam}/{hand}", "PointedPoint", "hand = left or right"),
    (
        "deixis/{cell}/pointer/{cam}/{hand}/{mode}",
        "PointedPoint",
        "each of pointer.modes (deixis, reference) on the same frames",
    ),
    ("deixis/{cell}/pointer/{cam}/projection", "JPEG bytes", "annotated view, throttled"),
    (
        "deixis/{cell}/pointer/{cam}/confirm",
        "PointingConfirmation",
        "a confirmed selection: gesture point and true target, workplane",
    ),
    (
        "deixis/{cell}/pointer/{cam}/confirm/reset",
        "PointingReset",
        "forget the online correction",
    ),
    ("deixis/{cell}/workspace", "Workspace", "corners, plane, workplane frame; queryable too"),
    ("deixis/{cell}/detections", "Detections", "objects with class, id, position, score"),
    ("deixis/{cell}/speech/transcript", "Transcript", "text, is_final, confidence"),
    ("deixis/{cell}/snap/{strategy}/_action/...", "action protocol", "strategy servers"),
    (
        "deixis/{cell}/snap/{variant}/{strategy}/_action/...",
        "action protocol",
        "a second snap instance (snap.variant)",
    ),
    ("deixis/{cell}/orchestrator/_action/...", "action protocol", "tasks: pick, place, give"),
    (
        "deixis/{cell}/robot/command",
        "RobotCommand",
        "workplane frame, and robot_base when a robot frame is known",
    ),
    (
        "deixis/{cell}/robot/frame",
        "RobotFrame",
        "robot base pose in the workplane (TF parent workplane); queryable too",
    ),
    ("deixis/{cell}/robot/tcp", "TcpPose", "the robot's tool tip, robot_base frame"),
    ("deixis/{cell}/feedback/say", "Say", "text for a speech synthesiser"),
    ("deixis/{cell}/status/{service}", "ServiceStatus", "counters, once a second"),
    ("deixis/{cell}/@alive/{service}/{instance}", "liveliness token", "one per running service"),
)
