"""Plausible operators and cameras for the robustness sweep (`deixis evaluate accuracy
--scenarios N`), drawn from documented ranges; pure (numpy and the simulation's own geometry).

One scenario can flatter a method: the default operator's pose happens to cancel part of the
reference's depth bias. The sweep draws N operators and cameras instead, each from these ranges
(uniform unless said):

- `height_m` 1.50-1.95 m (most adults); segment lengths follow from it, as in the sim;
- `elbow_bend_deg` 0-35 deg while pointing (a straight arm to a clearly bent one);
- `lean_deg` 0-12 deg forward lean while pointing;
- stance: `standing_position` x = board centre +-0.25 m, y 0.95-1.30 m (the table's far edge is
  at 0.76 m: close to it, up to a step back); `facing_deg` -20..20 deg (0 faces the camera);
- `handedness`: left with probability 0.3 (people: about 0.1; oversampled so that both
  hands are tested);
- `dominant_eye`: on the hand's side with probability 0.7 (eye-hand congruence), else the other;
- the camera, a RealSense D415 on a frame at the near edge: position x = board centre +-0.35 m,
  y -0.75..-0.30 m, z 1.20-1.80 m above the table; look-at x 0.25-0.55, y 0.45-0.75,
  z 0.15-0.40 m (the default looks at (0.40, 0.60, 0.28)); no roll; intrinsics as the cell's;
- `eye_weight` 0.10-0.50: where the operator's aim line starts, from the shoulder (0) to the
  sighting eye (1). The sim's default operator aims at 0.28; people differ (a quick gesture sits
  nearer the shoulder, a sighted one nearer the eye), and a ray whose origin is fitted to one value
  must show what it loses at the others. It is drawn from its own stream,
  `default_rng([seed, i, EYE_WEIGHT_STREAM])`, once per scenario, so the other draws do not shift
  (a try the view check judged differently with the new aim would be the only change);
- `sim.seed`: each scenario its own session noise.

A draw is kept when the simulated camera (the sim's own projection and operator model) sees the
board's four corner markers whole (their outer corners) and the operator's upper body (shoulders, elbows, wrists, index tips,
eyes) at rest and holding every gesture of the protocol (every board target, both hands), inside
the 640x480 image with a margin, and all of them between 0.5 and 3.0 m from the camera (the
D415's usable depth range); else it is drawn again, at most `MAX_TRIES` times.

Scenario i is drawn from `numpy.random.default_rng([seed, i])`: the first k scenarios of a sweep
are the same whatever N is.

`REPORTING_SEED`, the default `--scenario-seed`, is the seed whose figures are reported (the
README cites it). Nothing may be tuned on it: tune on `TUNING_SEEDS`, which are kept apart, then
report on `REPORTING_SEED`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lab.evaluate.toml_literal import override
from settings.base import Hand, Vec2, Vec3
from settings.sim import CameraConfig, ScriptConfig, ScriptStep, SimConfig

#: The seed of reported sweeps (the default `--scenario-seed`). Never tune on it.
REPORTING_SEED = 2026
#: Seeds to tune on (anything chosen by looking at sweep results); none is REPORTING_SEED.
TUNING_SEEDS: tuple[int, ...] = tuple(range(101, 111))

HEIGHT_M: Vec2 = (1.50, 1.95)
ELBOW_BEND_DEG: Vec2 = (0.0, 35.0)
LEAN_DEG: Vec2 = (0.0, 12.0)
STANCE_X_OFFSET_M = 0.25  # either side of the board's centre
STANCE_Y_M: Vec2 = (0.95, 1.30)
FACING_DEG: Vec2 = (-20.0, 20.0)
LEFT_HANDED_P = 0.3
EYE_ON_HAND_SIDE_P = 0.7
CAMERA_X_OFFSET_M = 0.35  # either side of the board's centre
CAMERA_Y_M: Vec2 = (-0.75, -0.30)
CAMERA_Z_M: Vec2 = (1.20, 1.80)
LOOK_AT_X_M: Vec2 = (0.25, 0.55)
LOOK_AT_Y_M: Vec2 = (0.45, 0.75)
LOOK_AT_Z_M: Vec2 = (0.15, 0.40)
EYE_WEIGHT: Vec2 = (0.10, 0.50)
#: The third entropy word of the eye weight's own random stream (see the module docstring).
EYE_WEIGHT_STREAM = 1
#: D415 depth: usable from about 0.5 m; its error grows with z^2, about 2 % at 2 m.
DEPTH_RANGE_M: Vec2 = (0.5, 3.0)
#: Pixels inside the 640x480 image edge that every checked point must keep.
MARGIN_PX = 10.0
MAX_TRIES = 200
#: The operator's joints that must stay in view (the rays of every pointer mode use them).
UPPER_BODY = tuple(
    f"{side}_{joint}"
    for side in ("left", "right")
    for joint in ("shoulder", "elbow", "wrist", "index_tip", "eye")
)


class ScenarioError(ValueError):
    """No draw met the visibility check within MAX_TRIES (a cell whose board no camera sees)."""


@dataclass(frozen=True, slots=True)
class Scenario:
    """One drawn operator and camera; `tries`: draws it took to pass the visibility check."""

    index: int
    height_m: float
    elbow_bend_deg: float
    lean_deg: float
    standing_position: Vec2
    facing_deg: float
    handedness: Hand
    dominant_eye: Hand
    camera_position: Vec3
    camera_look_at: Vec3
    sim_seed: int
    eye_weight: float = 0.28
    tries: int = 1

    def parameters(self) -> dict[str, Any]:
        """The drawn values, JSON-ready (tuples as lists)."""
        out = asdict(self)
        out.pop("index")
        return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}

    def overrides(self) -> list[str]:
        """The scenario as `--set` arguments (they go after the user's)."""
        op = "sim.operator."
        return [
            override("sim.seed", self.sim_seed),
            override(op + "height_m", self.height_m),
            override(op + "elbow_bend_deg", self.elbow_bend_deg),
            override(op + "lean_deg", self.lean_deg),
            override(op + "standing_position", list(self.standing_position)),
            override(op + "facing_deg", self.facing_deg),
            override(op + "handedness", self.handedness),
            override(op + "dominant_eye", self.dominant_eye),
            override(op + "eye_weight", self.eye_weight),
            override("sim.camera.position", list(self.camera_position)),
            override("sim.camera.look_at", list(self.camera_look_at)),
        ]

    def label(self) -> str:
        """A one-line description for progress output."""
        cx, cy, cz = self.camera_position
        return (
            f"{self.handedness}-handed, {self.dominant_eye} eye, {self.height_m:.2f} m, "
            f"elbow {self.elbow_bend_deg:.0f} deg, lean {self.lean_deg:.0f} deg, aim eye "
            f"weight {self.eye_weight:.2f}, facing {self.facing_deg:+.0f} deg at ({self.standing_position[0]:.2f}, "
            f"{self.standing_position[1]:.2f}); camera at ({cx:.2f}, {cy:.2f}, {cz:.2f})"
        )

    def apply(self, base: SimConfig) -> SimConfig:
        """`base` with this scenario's operator, camera and seed (no other change)."""
        operator = base.operator.model_copy(
            update={
                "height_m": self.height_m,
                "elbow_bend_deg": self.elbow_bend_deg,
                "lean_deg": self.lean_deg,
                "standing_position": self.standing_position,
                "facing_deg": self.facing_deg,
                "handedness": self.handedness,
                "dominant_eye": self.dominant_eye,
                "eye_weight": self.eye_weight,
            }
        )
        camera = CameraConfig.model_validate(
            {
                **base.camera.model_dump(),
                "position": self.camera_position,
                "look_at": self.camera_look_at,
            }
        )
        return base.model_copy(
            update={"seed": self.sim_seed, "operator": operator, "camera": camera}
        )


#: The columns of `parameter_cells`, for a sweep report's per-scenario table.
PARAMETER_COLUMNS: tuple[str, ...] = (
    "hand",
    "eye",
    "height m",
    "elbow deg",
    "lean deg",
    "aim eye w",
    "facing deg",
    "stance",
    "camera",
)


def parameter_cells(p: Mapping[str, Any]) -> list[object]:
    """A scenario's drawn parameters (`Scenario.parameters()`, as in the JSON) as table cells,
    so every sweep's report describes its scenarios alike."""
    return [
        p["handedness"],
        p["dominant_eye"],
        f"{p['height_m']:.2f}",
        f"{p['elbow_bend_deg']:.0f}",
        f"{p['lean_deg']:.0f}",
        f"{p['eye_weight']:.2f}",
        f"{p['facing_deg']:+.0f}",
        "({:.2f}, {:.2f})".format(*p["standing_position"]),
        "({:.2f}, {:.2f}, {:.2f})".format(*p["camera_position"]),
    ]


def _u(rng: np.random.Generator, lo_hi: Vec2, digits: int) -> float:
    return round(float(rng.uniform(*lo_hi)), digits)


def _draw_one(
    rng: np.random.Generator, index: int, board_centre_x: float, tries: int, eye_weight: float
) -> Scenario:
    c = board_centre_x
    handedness: Hand = "left" if rng.random() < LEFT_HANDED_P else "right"
    other: Hand = "right" if handedness == "left" else "left"
    eye = handedness if rng.random() < EYE_ON_HAND_SIDE_P else other
    return Scenario(
        index=index,
        height_m=_u(rng, HEIGHT_M, 3),
        elbow_bend_deg=_u(rng, ELBOW_BEND_DEG, 1),
        lean_deg=_u(rng, LEAN_DEG, 1),
        standing_position=(
            _u(rng, (c - STANCE_X_OFFSET_M, c + STANCE_X_OFFSET_M), 3),
            _u(rng, STANCE_Y_M, 3),
        ),
        facing_deg=_u(rng, FACING_DEG, 1),
        handedness=handedness,
        dominant_eye=eye,
        camera_position=(
            _u(rng, (c - CAMERA_X_OFFSET_M, c + CAMERA_X_OFFSET_M), 3),
            _u(rng, CAMERA_Y_M, 3),
            _u(rng, CAMERA_Z_M, 3),
        ),
        camera_look_at=(
            _u(rng, LOOK_AT_X_M, 3),
            _u(rng, LOOK_AT_Y_M, 3),
            _u(rng, LOOK_AT_Z_M, 3),
        ),
        sim_seed=int(rng.integers(0, 2**31 - 1)),
        eye_weight=eye_weight,
        tries=tries,
    )


def protocol_config(base: SimConfig) -> SimConfig:
    """`base` playing the protocol's full script: every board target with each hand once."""
    steps = [
        ScriptStep(target=t, hand=hand)
        for hand in ("dominant", "non_dominant")
        for t in base.board.targets
    ]
    return base.model_copy(update={"script": ScriptConfig(steps=steps, loop=False)})


def view_points(config: SimConfig) -> dict[str, np.ndarray]:
    """The world points the camera must see: the board's paper corners, and the operator's
    upper body at rest and in the middle of every hold of the script (a hold barely moves)."""
    from services.sim.operator import OperatorModel

    b = config.board
    m = b.marker_size_m / 2.0
    out: dict[str, np.ndarray] = {
        f"board corner ({x:.2f}, {y:.2f})": np.array([x, y, 0.0])
        for x in (-m, b.width_m + m)
        for y in (-m, b.height_m + m)
    }
    op = config.operator
    model = OperatorModel(config)
    times: list[tuple[str, float]] = [("rest", 0.0)]
    for s in model.steps:
        held = s.start + op.pause_s + op.raise_s + op.settle_s
        times.append((f"{s.target} {s.hand}", held + 0.5 * s.hold_s))
    for what, t in times:
        pose = model.pose_at(t)
        for joint in UPPER_BODY:
            out[f"{joint} ({what})"] = pose.joints[joint]
    return out


def view_problems(config: SimConfig) -> list[str]:
    """What the simulated camera does not see (empty when it sees everything it must)."""
    from services.sim.scene import REFERENCE_SIZE, intrinsics_for, project, transform
    from services.sim.scene import world_to_camera as w2c

    intr = intrinsics_for(config, *REFERENCE_SIZE)
    m = w2c(config)
    points = view_points(config)
    names = list(points)
    world = np.stack(list(points.values()))
    cam = transform(m, world)
    problems: list[str] = []
    dist = np.linalg.norm(cam, axis=1)
    lo, hi = DEPTH_RANGE_M
    for name, p, d in zip(names, cam, dist, strict=True):
        if p[2] <= 0.05:
            problems.append(f"{name} behind the camera")
        elif not lo <= d <= hi:
            problems.append(f"{name} at {d:.2f} m, outside {lo}-{hi} m")
    ahead = cam[:, 2] > 0.05
    if ahead.any():
        uv = project(intr, cam[ahead])
        w, h = REFERENCE_SIZE
        for name, (u, v) in zip(
            [n for n, a in zip(names, ahead, strict=True) if a], uv, strict=True
        ):
            if not (MARGIN_PX <= u <= w - 1 - MARGIN_PX and MARGIN_PX <= v <= h - 1 - MARGIN_PX):
                problems.append(f"{name} out of the image at ({u:.0f}, {v:.0f})")
    return problems


def draw_scenario(seed: int, index: int, base: SimConfig | None = None) -> Scenario:
    """Scenario `index` of sweep `seed`, redrawn until the camera sees the board and operator."""
    base = base if base is not None else SimConfig()
    rng = np.random.default_rng([seed, index])
    eye_weight = _u(np.random.default_rng([seed, index, EYE_WEIGHT_STREAM]), EYE_WEIGHT, 3)
    checked = protocol_config(base)
    last: list[str] = []
    for tries in range(1, MAX_TRIES + 1):
        scenario = _draw_one(rng, index, base.board.width_m / 2.0, tries, eye_weight)
        last = view_problems(scenario.apply(checked))
        if not last:
            return scenario
    raise ScenarioError(
        f"scenario {index} of seed {seed}: no draw in {MAX_TRIES} saw the board and the "
        f"operator (last: {last[0]}); check sim.board and sim.camera in the cell"
    )


def draw_scenarios(
    n: int, seed: int = REPORTING_SEED, base: SimConfig | None = None
) -> list[Scenario]:
    """N scenarios, deterministic per (seed, base cell); `base` defaults to the default cell."""
    if n < 1:
        raise ValueError(f"need at least 1 scenario, got {n}")
    if seed < 0:
        raise ValueError(f"scenario seed must be >= 0, got {seed}")
    return [draw_scenario(seed, i, base) for i in range(n)]
