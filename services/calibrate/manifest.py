"""The calibrators' keys (`deixis calibrate aruco` and `deixis calibrate web`)."""

from __future__ import annotations

from schemas.camera import Frame
from schemas.workspace import Workspace
from services.runtime.manifest import KeyUse, Manifest, Policy

MANIFEST = Manifest(
    "calibrate",
    "deixis calibrate aruco|web: the workspace from the camera, handed to the running services",
    (
        KeyUse("subscribe", "deixis/{cell}/camera/{cam}/frame", Frame, Policy.LATEST, 1),
        KeyUse("publish", "deixis/{cell}/workspace", Workspace, note="the new table"),
        KeyUse(
            "query",
            "deixis/{cell}/workspace",
            Workspace,
            note="how many running services answer with the new corners",
        ),
    ),
    kind="tool",
)
