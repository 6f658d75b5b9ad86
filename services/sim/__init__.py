"""Simulated work cell: a pure numpy + OpenCV RGB-D source with ground truth (no I/O)."""

from services.sim.cell import SimFrame, SimTruthData, SimulatedCell
from settings.sim import SimConfig

__all__ = ["SimConfig", "SimFrame", "SimTruthData", "SimulatedCell"]
