"""`measure_targets` against a running simulated camera and pointer, compared with the sim's truth."""

from __future__ import annotations

import asyncio
from collections.abc import Mapping

import numpy as np
import pytest

from lab.evaluate.target_truth import TargetTruth, TargetTruthError, measure_targets
from services.runtime.node import Node
from services.sim.scene import targets_camera, targets_workplane
from settings import Settings
from tests.helpers.net import Net
from tests.helpers.processes import run_deixis, start_deixis, stop_deixis

pytestmark = pytest.mark.integration

NAMES = [f"T{i}" for i in range(1, 11)]
SAMPLES = 4


async def _measure(
    settings: Settings, wrong_board: Settings
) -> tuple[dict[str, TargetTruth], list[dict[str, int]], str]:
    node = Node("tester", settings, announce=False)
    seen: list[dict[str, int]] = []

    def progress(counts: Mapping[str, int]) -> None:
        seen.append(dict(counts))

    try:
        result = await measure_targets(node, settings, NAMES, SAMPLES, 60.0, progress)
        # A board setting that says T3 carries marker 42, while the camera sees marker 3 there.
        try:
            await measure_targets(node, wrong_board, ["T3"], 2, 2.0)
            error = ""
        except TargetTruthError as exc:
            error = str(exc)
        return result, seen, error
    finally:
        await node.close()


def test_measured_targets_match_the_simulated_board(net: Net) -> None:
    up = start_deixis(
        "up", "--seconds", "120", "--json", "--quiet", "--set", 'services=["camera","pointer"]',
        env=net.env,
    )  # fmt: skip
    try:
        # The pointer answers the workspace query once it is up.
        echo = run_deixis(
            "echo", "deixis/demo/status/pointer", "--count", "1", "--seconds", "40",
            env=net.env, timeout=60,
        )  # fmt: skip
        assert echo.returncode == 0 and echo.stdout.strip(), echo.stderr[-2000:]
        settings = net.settings()
        wrong = net.settings("workspace.board.target_marker_ids.T3=42")
        result, progress, error = asyncio.run(_measure(settings, wrong))
    finally:
        code, _, err = stop_deixis(up)
    assert code == 0, err[-3000:]
    assert list(result) == NAMES
    true_cam = targets_camera(settings.sim)
    true_wp = targets_workplane(settings.sim)
    errors = {n: float(np.linalg.norm(t.camera - true_cam[n])) for n, t in result.items()}
    print("\nerror per target (mm):", {n: round(e * 1000, 2) for n, e in errors.items()})
    assert max(errors.values()) < 0.004
    for name, t in result.items():
        assert np.linalg.norm(t.workplane - true_wp[name]) < 0.004
        assert t.detections == SAMPLES and t.std_m < 0.003
    assert progress and progress[-1] == dict.fromkeys(NAMES, SAMPLES)
    assert error.startswith("after 2 s: target marker T3 (marker 42) not seen in "), error
    assert "target_marker_ids" in error


def test_no_camera_is_said_plainly(net: Net, hub: object) -> None:
    async def main() -> str:
        settings = net.settings()
        node = Node("tester", settings, announce=False)
        try:
            with pytest.raises(TargetTruthError) as info:
                await measure_targets(node, settings, ["T1"], 2, 1.5)
            return str(info.value)
        finally:
            await node.close()

    text = asyncio.run(main())
    assert text.startswith("no camera frames on deixis/demo/camera/cam0/frame within 1.5 s"), text
