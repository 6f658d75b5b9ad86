"""The camera's keys (checked by its node at every declaration; rendered into README.md)."""

from __future__ import annotations

from schemas.camera import CameraInfo, Frame
from schemas.interaction import Detections, Transcript
from schemas.sim import SimTruth
from schemas.workspace import Workspace
from services.runtime.manifest import KeyUse, Manifest, Policy, announced

SIM = "camera.source = synthetic"
#: The simulated cell knows its table; a calibrated cell's own workspace wins.
TABLE = "camera.source = synthetic, no workspace.file or workspace.corners"

MANIFEST = Manifest(
    "camera",
    "colour + aligned depth frames with their intrinsics; the simulated cell's truth and senses",
    (
        KeyUse("publish", "deixis/{cell}/camera/{cam}/frame", Frame, note="every capture"),
        KeyUse("publish", "deixis/{cell}/camera/{cam}/info", CameraInfo, note="once at start"),
        KeyUse("serve", "deixis/{cell}/camera/{cam}/info", CameraInfo, note="for late joiners"),
        KeyUse("publish", "deixis/{cell}/sim/{cam}/truth", SimTruth, when=SIM, note="per frame"),
        KeyUse("publish", "deixis/{cell}/workspace", Workspace, when=TABLE, note="once at start"),
        KeyUse("serve", "deixis/{cell}/workspace", Workspace, when=TABLE),
        KeyUse(
            "subscribe",
            "deixis/{cell}/workspace",
            Workspace,
            Policy.FIFO,
            16,
            when=TABLE,
            note="a calibrator's table supersedes the source's",
        ),
        KeyUse(
            "publish",
            "deixis/{cell}/speech/transcript",
            Transcript,
            when=SIM,
            note="the scripted session's words",
        ),
        KeyUse(
            "publish",
            "deixis/{cell}/detections",
            Detections,
            when=SIM,
            note="every object, sim.detections.rate_hz",
        ),
        *announced(),
    ),
)
