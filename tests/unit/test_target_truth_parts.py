"""Target ground truth from the target markers, on frames the simulated cell renders in process."""

from __future__ import annotations

import numpy as np
import pytest

from lab.evaluate.target_truth import (
    TargetSampler,
    TargetTruth,
    TargetTruthError,
    detect_targets,
    stderr_progress,
    target_truth,
)
from services.geometry import Intrinsics
from services.sim import SimConfig, SimulatedCell
from services.sim.scene import targets_workplane
from services.workspace.model import WorkspaceModel
from settings.sim import ObjectConfig
from tests.helpers.sim_camera import geometry_intrinsics

NAMES = [f"T{i}" for i in range(1, 11)]
OTHER_POSE = {"seed": 3, "camera": {"position": (0.3, -0.6, 1.6)}}
#: Every 7th frame: the operator at rest, raising, holding and lowering over the script.
STEP = 7


def _intr(cell: SimulatedCell) -> Intrinsics:
    return geometry_intrinsics(cell.intrinsics)


def _sample(
    cell: SimulatedCell, samples: int, frames: int, with_depth: bool = True
) -> TargetSampler:
    sampler = TargetSampler(cell.config.board, NAMES, samples)
    for k in range(frames):
        if sampler.done():
            break
        f = cell.render(k * STEP)
        depth = f.depth if with_depth else None
        sampler.add_frame(f.color, depth, cell.depth_scale, _intr(cell))
    return sampler


@pytest.fixture(scope="module")
def default_cell() -> SimulatedCell:
    return SimulatedCell(SimConfig(), 640, 480, 30.0)


def test_every_target_marker_is_found_in_nearly_every_frame(default_cell: SimulatedCell) -> None:
    frames = 24
    found = dict.fromkeys(NAMES, 0)
    at_rest = 0
    truth = default_cell.targets_camera()
    for k in range(frames):
        f = default_cell.render(k * STEP)
        seen = detect_targets(
            f.color, f.depth, default_cell.depth_scale, _intr(default_cell),
            default_cell.config.board, NAMES,
        )  # fmt: skip
        if f.truth.phase == "rest":  # nothing over the board: every marker, every time
            at_rest += 1
            assert sorted(seen) == sorted(NAMES), (k * STEP, sorted(seen))
        for name, obs in seen.items():
            found[name] += 1
            assert obs.method == "depth"
            # One frame's depth-corrected centre is already within a few millimetres.
            assert np.linalg.norm(obs.position - truth[name]) < 0.006, name
    print("\ndetections per target:", {n: f"{c}/{frames}" for n, c in found.items()})
    assert at_rest >= 3
    # While pointing, the operator's arm covers a marker now and then.
    assert all(c >= frames * 0.6 for c in found.values()), found


def _errors_mm(cell: SimulatedCell, result: dict[str, TargetTruth]) -> dict[str, float]:
    truth = cell.targets_camera()
    errors = {n: float(np.linalg.norm(t.camera - truth[n])) * 1000 for n, t in result.items()}
    print("\nerror per target (mm):", {n: round(e, 2) for n, e in errors.items()})
    return errors


def test_mean_of_detections_matches_the_sim_targets_within_3_mm(
    default_cell: SimulatedCell,
) -> None:
    sampler = _sample(default_cell, samples=10, frames=40)
    assert sampler.done(), sampler.counts()
    workspace = WorkspaceModel.from_corners("cam0", default_cell.corners_camera(), "sim")
    result = sampler.result(workspace)
    assert list(result) == NAMES
    assert max(_errors_mm(default_cell, result).values()) < 3.0
    truth_wp = targets_workplane(default_cell.config)
    for name, t in result.items():
        assert t.camera.shape == (3,) and t.workplane.shape == (3,)
        assert np.linalg.norm(t.workplane - truth_wp[name]) < 0.003
        assert abs(t.workplane[2]) < 0.001  # on the table
        assert t.detections == 10 and 0 <= t.std_m < 0.003 and t.rejected >= 0


def test_another_pose_and_a_covered_target_named_with_what_to_check() -> None:
    """Seed 3 from another camera pose, with a tray lying on T3: the other nine still match."""
    tray = ObjectConfig(
        id="tray", class_name="tray", group="tray", position=(0.50, 0.12),
        size=(0.10, 0.10, 0.01), shape="box",
    )  # fmt: skip
    cell = SimulatedCell(SimConfig.model_validate({**OTHER_POSE, "objects": [tray]}))
    sampler = _sample(cell, samples=5, frames=20)
    assert sampler.missing() == ["T3"]
    workspace = WorkspaceModel.from_corners("cam0", cell.corners_camera())
    with pytest.raises(TargetTruthError) as info:
        sampler.result(workspace)
    text = str(info.value)
    assert "T3 (marker 3) not seen in 20 frames" in text
    for hint in ("covered", "lighting", "target_marker_size_m = 0.07", "DICT_ARUCO_ORIGINAL"):
        assert hint in text
    rest = {n: target_truth(obs, workspace) for n, obs in sampler.observations.items() if obs}
    assert sorted(rest) == sorted(n for n in NAMES if n != "T3")
    assert all(t.detections == 5 for t in rest.values())
    assert max(_errors_mm(cell, rest).values()) < 4.0


def test_without_depth_nothing_counts_and_the_error_says_why(default_cell: SimulatedCell) -> None:
    sampler = _sample(default_cell, samples=2, frames=2, with_depth=False)
    assert sampler.counts() == dict.fromkeys(NAMES, 0)
    with pytest.raises(TargetTruthError) as info:
        sampler.result(WorkspaceModel.from_corners("cam0", default_cell.corners_camera()))
    text = str(info.value)
    assert text.startswith("target markers T1 (marker 1) (2x), T2 (marker 2) (2x)")
    assert "seen but never with 30 valid depth pixels under it" in text
    assert "depth stream" in text


def test_unknown_or_unmarked_targets_are_refused() -> None:
    board = SimConfig().board
    with pytest.raises(TargetTruthError, match=r"unknown targets \['T11'\]"):
        TargetSampler(board, ["T1", "T11"], 5)
    bare = board.model_copy(update={"target_marker_ids": {"T1": 1}})
    with pytest.raises(TargetTruthError, match=r"targets \['T2'\] carry no ArUco marker"):
        TargetSampler(bare, ["T1", "T2"], 5)
    with pytest.raises(ValueError, match="samples must be >= 1"):
        TargetSampler(board, ["T1"], 0)


def test_progress_prints_changes_and_the_end(capsys: pytest.CaptureFixture[str]) -> None:
    show = stderr_progress(2)
    show({"T1": 0, "T2": 0})
    show({"T1": 0, "T2": 0})  # unchanged: nothing
    show({"T1": 2, "T2": 2})  # done: shown at once
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == ["targets: T1 0/2  T2 0/2", "targets: T1 2/2  T2 2/2"]
