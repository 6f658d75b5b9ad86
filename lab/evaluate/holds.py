"""How long a scripted gesture holds: long enough for N pointed points at the pipeline's rate.

The simulated pose backend keeps the camera's rate. A pose model on a CPU cell PC does not: BlazePose
on these 2 cores, with the simulated camera rendering beside it, keeps 15-25 of 30 fps, with
load. Holds sized for the camera's rate would then end short of N points, a shortfall of the
script and not of the pipeline. `--hold S` on every protocol overrides the rule.
"""

from __future__ import annotations

from settings import Settings

#: Points the pipeline drops must not cost samples: 40 % to spare.
HOLD_SPARE = 1.4
#: Settling at the start of the hold.
HOLD_EXTRA_S = 0.5
#: The share of the camera's rate a pose model is expected to keep on a CPU: the loaded end of the
#: range above, so the holds suffice when the machine is busy too.
MODEL_RATE_SHARE = 0.5


def pipeline_rate_hz(settings: Settings) -> float:
    """Pointed points per second the holds are sized for."""
    fps = settings.camera.fps
    return fps if settings.pose.backend == "simulated" else fps * MODEL_RATE_SHARE


def hold_seconds(samples: int, rate_hz: float) -> float:
    """N points at `rate_hz`, with the spare, plus settling."""
    return HOLD_SPARE * samples / rate_hz + HOLD_EXTRA_S
