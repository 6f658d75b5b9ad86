"""The pointer loads the workspace file, takes published ones, refuses bad ones and keeps the
last good one; after a calibration `deixis up --json` reports workplane errors that match."""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
import zenoh
from numpy.typing import NDArray

from schemas import keys
from schemas.codec import decode, encode
from schemas.status import ServiceStatus
from schemas.workspace import Workspace
from services.calibrate.aruco import ArucoCalibration
from services.sim import SimConfig, SimulatedCell
from services.sim.scene import board_corners_camera
from services.workspace.file import save_workspace
from services.workspace.model import WorkspaceModel
from tests.helpers.net import Net
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd, last_json_line, run_deixis, wait_until
from tests.helpers.sim_camera import geometry_intrinsics

pytestmark = pytest.mark.integration

TRUE_CORNERS = board_corners_camera(SimConfig())
CELL = "demo"


def _client(net: Net) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def _query(session: zenoh.Session, key: str) -> Workspace | None:
    for reply in session.get(key, timeout=2.0):
        if reply.ok is not None:
            return decode(reply.ok.payload.to_bytes(), Workspace)
    return None


def _corners(msg: Workspace | None) -> NDArray[np.float64]:
    assert msg is not None
    return np.array([c.as_tuple() for c in msg.corners])


def test_pointer_reloads_published_and_edited_workspaces_and_keeps_the_last_good(
    net: Net, hub: object, tmp_path: Path
) -> None:
    path = tmp_path / "ws.json"
    save_workspace(path, WorkspaceModel.from_corners("cam0", TRUE_CORNERS, "aruco"))
    proc = subprocess.Popen(
        deixis_cmd(
            "run", "pointer", "--set", f"workspace.file={path}", "--set", "workspace.watch_s=0.2",
            "--set", "status_interval_s=0.3",
        ),
        cwd=ROOT, env=net.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        stdin=subprocess.DEVNULL,
    )  # fmt: skip
    session = _client(net)
    statuses: list[ServiceStatus] = []
    sub = session.declare_subscriber(
        keys.status(CELL, "pointer"),
        lambda s: statuses.append(decode(s.payload.to_bytes(), ServiceStatus)),
    )
    key = keys.workspace(CELL)
    try:
        assert wait_until(lambda: _query(session, key) is not None, 30)
        first = _query(session, key)
        assert first is not None and first.source == "aruco"
        assert np.allclose(_corners(first), TRUE_CORNERS)
        # A malformed edit of the file is refused; the last good workspace stays.
        path.write_text('{"workspace": {"camera_id": "cam0", "corners": [[0, 0, 1]', "utf-8")
        assert wait_until(
            lambda: (
                bool(statuses) and statuses[-1].rejected_reasons.get("bad_workspace_file", 0) >= 1
            ),
            10,
        )
        assert np.allclose(_corners(_query(session, key)), TRUE_CORNERS)
        # Collinear corners published on the key are refused too.
        bad = WorkspaceModel.from_corners("cam0", TRUE_CORNERS, "web").to_message()
        for i, c in enumerate(bad.corners):
            c.x, c.y, c.z = 0.1 * i, 0.0, 1.5
        _put(session, key, bad)
        assert wait_until(lambda: statuses[-1].rejected_reasons.get("bad_workspace", 0) >= 1, 10)
        assert np.allclose(_corners(_query(session, key)), TRUE_CORNERS)
        # A good one replaces it at once.
        moved = WorkspaceModel.from_corners(
            "cam0", TRUE_CORNERS + np.array([0.0, 0.0, 0.02]), "web"
        )
        _put(session, key, moved.to_message())
        assert wait_until(lambda: (_query(session, key) or first).source == "web", 10)
        assert np.allclose(_corners(_query(session, key)), moved.corners)
    finally:
        sub.undeclare()
        session.close()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err[-3000:]
    assert "refused, keeping the last good one" in err and "collinear" in err


def _put(session: zenoh.Session, key: str, msg: Workspace) -> None:
    payload, encoding = encode(msg)
    session.put(key, payload, encoding=zenoh.Encoding(encoding))


def test_a_bad_file_with_nothing_to_fall_back_on_stops_the_pointer_with_the_reason(
    net: Net, tmp_path: Path
) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("not json", encoding="utf-8")
    result = run_deixis(
        "run", "pointer", "--set", f"workspace.file={bad}", "--set", "camera.source=playback",
        env=net.env, timeout=60,
    )  # fmt: skip
    assert result.returncode == 3, result.stderr[-2000:]
    assert f"workspace file refused: {bad}: malformed: not JSON" in result.stderr


def test_after_calibration_up_reports_workplane_errors_that_agree(net: Net, tmp_path: Path) -> None:
    cfg = SimConfig()
    cell = SimulatedCell(cfg, 640, 480, 30.0)
    intr = geometry_intrinsics(cell.intrinsics)
    cal = ArucoCalibration(cfg.board, 20)
    for seq in range(60):
        frame = cell.render(seq)
        cal.add_frame(frame.color, frame.depth, cell.depth_scale, intr)
        if cal.done():
            break
    path = save_workspace(tmp_path / "ws.json", cal.result("cam0").workspace)
    result = run_deixis(
        "up", "--seconds", "14", "--json", "--set", f"workspace.file={path}",
        "--set", 'services=["camera","pose","pointer"]', env=net.env, timeout=90,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    summary = last_json_line(result.stdout)
    assert summary["workspace"]["source"] == "aruco"
    right = summary["pointer"]["right"]
    print(
        f"\ncamera-frame mean {right['mean_error_m'] * 100:.2f} cm, "
        f"workplane mean {right['workplane_mean_error_m'] * 100:.2f} cm"
    )
    assert right["evaluated"] >= 30
    assert 0.0 < right["mean_error_m"] < 0.12
    # Same points, two frames: a calibrated frame within ~1 mm and 0.1 degree of the truth
    # gives the same errors to a few millimetres.
    assert abs(right["workplane_mean_error_m"] - right["mean_error_m"]) < 0.004
    assert abs(right["workplane_median_error_m"] - right["median_error_m"]) < 0.004
