"""The snap service's keys (checked by its node at every declaration; rendered into README.md)."""

from __future__ import annotations

from schemas.action import SelectionFeedback, SelectionGoal, SelectionResult
from schemas.interaction import Detections, Transcript
from schemas.pointer import PointedPoint
from schemas.status import ServiceStatus
from services.runtime.manifest import KeyUse, Manifest, Policy, action_server, announced

SELECTION = (SelectionGoal, SelectionFeedback, SelectionResult)

MANIFEST = Manifest(
    "snap",
    "target selection strategies, each an action server",
    (
        KeyUse(
            "subscribe",
            "deixis/{cell}/pointer/{cam}/{hand}",
            PointedPoint,
            Policy.FIFO,
            512,
            when="no snap.pointer_mode",
            note="every point: stability needs consecutive ones",
            stream=True,
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/pointer/{cam}/{hand}/{mode}",
            PointedPoint,
            Policy.FIFO,
            512,
            when="snap.pointer_mode",
            stream=True,
        ),
        KeyUse("subscribe", "deixis/{cell}/detections", Detections, Policy.FIFO, 64),
        KeyUse("subscribe", "deixis/{cell}/speech/transcript", Transcript, Policy.FIFO, 64),
        KeyUse(
            "subscribe",
            "deixis/{cell}/status/*",
            ServiceStatus,
            Policy.FIFO,
            64,
            note="every service's clock offset (stamps from other PCs read in ours) and keys",
        ),
        *action_server("deixis/{cell}/snap/{strategy}", *SELECTION, when="no snap.variant"),
        *action_server("deixis/{cell}/snap/{variant}/{strategy}", *SELECTION, when="snap.variant"),
        *announced(),
    ),
)
