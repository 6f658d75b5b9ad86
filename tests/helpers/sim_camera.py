"""The simulated camera's intrinsics as the geometry's, for tests that deproject the sim's frames
without a CameraInfo message. Here and not in services/sim, which imports nothing of the product
it checks (services/sim/README.md)."""

from __future__ import annotations

from services.geometry import DistortionModel, Intrinsics
from services.sim.scene import CameraIntrinsics


def geometry_intrinsics(sim: CameraIntrinsics) -> Intrinsics:
    """The same camera, every field and the distortion kept."""
    return Intrinsics(
        width=sim.width,
        height=sim.height,
        fx=sim.fx,
        fy=sim.fy,
        ppx=sim.ppx,
        ppy=sim.ppy,
        model=DistortionModel(sim.model),
        coeffs=sim.coeffs,
    )
