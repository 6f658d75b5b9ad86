"""The online correction on a simulated session of 20 confirmed picks, with real services: the
pointer learns from each confirmation and the error falls.

The session is `deixis evaluate accuracy --online-correction`: after each target's hold the
evaluator confirms the deixis window's mean with the target's truth, as a robot's grasp would.
The default simulated operator has little systematic miss left to learn, so this one points
with a bent elbow (`sim.operator.elbow_bend_deg=35`, the top of the sweep's plausible range):
the shoulder->wrist ray then misses by centimetres the same way every time. The session casts
that ray (`pointer.ray=shoulder_wrist`): the default sighting ray through the fingertip misses
by about 1.3 cm here, too little systematic error for 20 confirmations to halve. Short, quick
gestures (faster raise, settle and lower, few points) keep the 20 picks to 39 s of script.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, run_deixis

pytestmark = pytest.mark.integration

QUICK = (
    'pointer.ray="shoulder_wrist"',
    "pointer.uncertainty.bias_sigma_m=0.047",
    "sim.operator.elbow_bend_deg=35",
    "sim.operator.raise_s=0.5",
    "sim.operator.settle_s=0.3",
    "sim.operator.lower_s=0.25",
    "sim.operator.pause_s=0.1",
)


def test_the_error_falls_over_a_session_of_20_confirmed_picks(net: Net) -> None:
    sets = [a for s in QUICK for a in ("--set", s)]
    result = run_deixis(
        "evaluate",
        "accuracy",
        "--online-correction",
        "--samples",
        "6",
        "--targets",
        "T1,T4,T6,T10",
        "--rounds",
        "5",
        "--hands",
        "dominant",
        "--json",
        *sets,
        env=net.env,
        timeout=240,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    summary = last_json_line(result.stdout)
    online = summary["online_correction"]["dominant"]
    seq = online["sequence"]
    assert len(seq) == 20 and summary["rounds"] == 5
    # Under load a window may end short of N points; it is confirmed on what it got (>= 3).
    assert online["confirmations"] >= 18, seq
    assert [r["confirmations_before"] for r in seq] == sorted(
        r["confirmations_before"] for r in seq
    )
    # Paired on the same frames: each gesture's published (corrected) error beside its frames'
    # own uncorrected hits, so a window spoiled by a loaded machine spoils both alike.
    late = [r for r in seq[-10:] if r["mean_error_m"] is not None]
    assert len(late) >= 8, seq
    corrected = float(np.median([r["mean_error_m"] for r in late]))
    uncorrected = float(np.median([r["uncorrected_error_m"] for r in late]))
    assert corrected < 0.5 * uncorrected, (corrected, uncorrected, seq)
    assert corrected < 0.035, seq
    # ... and it fell: the first gesture, before any confirmation, misses as uncorrected.
    start = next(r for r in seq if r["mean_error_m"] is not None)
    if start["confirmations_before"] == 0:
        assert start["mean_error_m"] > 0.7 * start["uncorrected_error_m"], start
    assert summary["settings"]["pointer"]["modes"] == ["deixis", "reference"]
    assert summary["settings"]["pointer"]["online_correction"]["enabled"] is True
    assert summary["services_clean"] is True
