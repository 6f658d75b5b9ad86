"""The calibrators' keys (`deixis calibrate aruco`, `web` and `robot`)."""

from __future__ import annotations

from schemas.camera import Frame
from schemas.robot import RobotFrame, TcpPose
from schemas.workspace import Workspace
from services.runtime.manifest import KeyUse, Manifest, Policy

MANIFEST = Manifest(
    "calibrate",
    "deixis calibrate aruco|web|robot: the workspace from the camera, the robot's frame from "
    "point pairs, handed to the running services",
    (
        KeyUse("subscribe", "deixis/{cell}/camera/{cam}/frame", Frame, Policy.LATEST, 1),
        KeyUse("publish", "deixis/{cell}/workspace", Workspace, note="the new table"),
        KeyUse(
            "query",
            "deixis/{cell}/workspace",
            Workspace,
            note="how many running services answer with the new corners",
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/robot/tcp",
            TcpPose,
            Policy.FIFO,
            256,
            when="calibrate robot --source tcp|sim",
            note="the tool tip while it touches the markers",
        ),
        KeyUse(
            "publish",
            "deixis/{cell}/robot/tcp",
            TcpPose,
            when="calibrate robot --source sim",
            note="the simulated robot's tool tip",
        ),
        KeyUse("publish", "deixis/{cell}/robot/frame", RobotFrame, note="the new robot frame"),
        KeyUse(
            "query",
            "deixis/{cell}/robot/frame",
            RobotFrame,
            note="how many running services answer with the new frame",
        ),
    ),
    kind="tool",
)
