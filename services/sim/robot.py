"""The simulated robot: its base pose on the table (the truth) and a tool tip that touches points.

Pure: time is passed in. ``SimTcp.touch`` sends the tip to a workplane point; it lifts off,
travels for ``move_s`` and lands where a real touch lands, ``tcp_noise_m`` off the point per
axis (drawn once per touch), then holds there with ``tcp_jitter_m`` of reading noise per sample.
Positions come out in the robot base frame, as a robot driver reports its TCP.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from settings.sim import RobotConfig, SimConfig

F64 = NDArray[np.float64]

#: Where the tip waits before its first touch: above the board's centre (workplane, m).
HOME_HEIGHT_M = 0.30


def rpy_matrix(rpy_deg: ArrayLike) -> F64:
    """R = Rz(yaw) Ry(pitch) Rx(roll), angles in degrees about the parent's fixed axes."""
    roll, pitch, yaw = (math.radians(float(a)) for a in np.asarray(rpy_deg).reshape(3))
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]], dtype=np.float64)
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]], dtype=np.float64)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]], dtype=np.float64)
    out: F64 = rz @ ry @ rx
    return out


def base_pose(robot: RobotConfig) -> F64:
    """The robot base's pose in the workplane as a 4x4 matrix, ``p_workplane = M p_base``
    (the truth)."""
    m = np.eye(4)
    m[:3, :3] = rpy_matrix(robot.base_rpy_deg)
    m[:3, 3] = robot.base_position
    return m


class SimTcp:
    """The tool tip: where it is at any time, in the base frame, as it moves between touches."""

    def __init__(self, config: SimConfig, seed: int | None = None) -> None:
        self.robot = config.robot
        self.base = base_pose(self.robot)
        self._to_base = np.linalg.inv(self.base)
        # Touches and reading noise draw apart, so where the touches land depends on the seed
        # alone, not on how many readings were taken in between.
        touch_seed, jitter_seed = np.random.SeedSequence(
            config.seed if seed is None else seed
        ).spawn(2)
        self._touch_rng = np.random.default_rng(touch_seed)
        self._jitter_rng = np.random.default_rng(jitter_seed)
        board = config.board
        home = np.array([board.width_m / 2, board.height_m / 2, HOME_HEIGHT_M])
        self._from = self._to = self.to_base(home)
        self._start = -math.inf
        # Workplane "up" in the base frame: the tip lifts off the table between touches.
        self._up = self.base[:3, :3].T @ np.array([0.0, 0.0, 1.0])

    def to_base(self, point_workplane: ArrayLike) -> F64:
        """A workplane point in the base frame, exactly (no noise)."""
        p = np.asarray(point_workplane, dtype=np.float64)
        out: F64 = self._to_base[:3, :3] @ p + self._to_base[:3, 3]
        return out

    def touch(self, point_workplane: ArrayLike, now: float) -> F64:
        """Start moving to touch ``point_workplane``; returns where the tip will land (base)."""
        self._from = self._ideal(now)
        noise = self._touch_rng.normal(0.0, self.robot.tcp_noise_m, 3)
        self._to = self.to_base(point_workplane) + noise
        self._start = now
        return self._to.copy()

    def moving(self, now: float) -> bool:
        return now - self._start < self.robot.move_s

    def _ideal(self, now: float) -> F64:
        s = min(max((now - self._start) / self.robot.move_s, 0.0), 1.0)
        ease = s * s * (3.0 - 2.0 * s)
        lift = self.robot.approach_m * math.sin(math.pi * s)
        out: F64 = self._from + (self._to - self._from) * ease + self._up * lift
        return out

    def position(self, now: float) -> F64:
        """The tip as its driver reads it now (base frame, m), reading noise included."""
        jitter = self._jitter_rng.normal(0.0, self.robot.tcp_jitter_m, 3)
        out: F64 = self._ideal(now) + jitter
        return out
