"""`[sim]`: the simulated work cell; ``SimConfig()`` is the default scenario.

Every length is in metres, every angle in degrees (config only), every time in seconds. Positions
are in the world frame, which *is* the workplane frame: origin at the centre of ArUco marker 100,
x toward marker 103, y toward marker 101, z up (out of the table). The camera looks across the
board toward the operator, who stands beyond the far (y = board height) edge facing the camera.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from settings.base import Hand, HandChoice, Rgb, Section, Vec2, Vec3
from settings.board import BoardConfig

Coeffs5 = tuple[float, float, float, float, float]
DistortionName = Literal["none", "brown_conrady", "modified_brown_conrady"]


class CameraConfig(Section):
    """Extrinsics in the world frame and D415-like colour intrinsics (fx, fy for 640x480)."""

    position: Vec3 = (0.40, -0.50, 1.55)
    look_at: Vec3 = (0.40, 0.60, 0.28)
    up: Vec3 = (0.0, 0.0, 1.0)
    fx: float = Field(default=500.0, gt=0, description="pixels at 640x480")
    fy: float = Field(default=500.0, gt=0, description="pixels at 640x480")
    distortion_model: DistortionName = "none"
    distortion_coeffs: Coeffs5 = (0.0, 0.0, 0.0, 0.0, 0.0)
    depth_scale: float = Field(default=0.001, gt=0, description="metres per depth unit")
    min_range_m: float = Field(default=0.3, ge=0)
    max_range_m: float = Field(default=6.0, gt=0)

    @model_validator(mode="after")
    def _sane(self) -> CameraConfig:
        if self.max_range_m <= self.min_range_m:
            raise ValueError("max_range_m must exceed min_range_m")
        if self.position == self.look_at:
            raise ValueError("camera look_at must differ from its position")
        return self


class TableConfig(Section):
    """The physical table around the board; its top is the plane z = 0."""

    x_range: Vec2 = (-0.45, 1.25)
    y_range: Vec2 = (-0.35, 0.76)
    height_m: float = Field(default=0.90, gt=0, description="top above the floor")
    thickness_m: float = Field(default=0.04, gt=0)
    texture: Literal["wood", "grey"] = "wood"
    wall_y_m: float = Field(default=2.6, description="back wall behind the operator")


class ObjectConfig(Section):
    """A graspable object lying on the table (footprint centre at ``position``, z = 0)."""

    id: str = Field(min_length=1)
    class_name: str
    group: str
    position: Vec2
    size: Vec3 = Field(description="x, y, z extents; a cylinder uses x as its diameter")
    shape: Literal["cylinder", "box"] = "cylinder"
    yaw_deg: float = 0.0
    color: Rgb = (150, 150, 155)


def _default_objects() -> list[ObjectConfig]:
    return [
        ObjectConfig(
            id="bolt_s1",
            class_name="small bolt",
            group="small_bolt",
            position=(0.31, 0.215),
            size=(0.018, 0.018, 0.035),
            color=(165, 165, 170),
        ),
        ObjectConfig(
            id="bolt_s2",
            class_name="small bolt",
            group="small_bolt",
            position=(0.49, 0.215),
            size=(0.018, 0.018, 0.035),
            color=(165, 165, 170),
        ),
        ObjectConfig(
            id="bolt_b1",
            class_name="big bolt",
            group="big_bolt",
            position=(0.26, 0.40),
            size=(0.03, 0.03, 0.06),
            color=(120, 122, 130),
        ),
        ObjectConfig(
            id="screwdriver",
            class_name="screwdriver",
            group="screwdriver",
            position=(0.54, 0.37),  # between the rows, clear of the target markers
            size=(0.19, 0.028, 0.028),
            shape="box",
            yaw_deg=0.0,
            color=(200, 40, 35),
        ),
    ]


class OperatorConfig(Section):
    """The pointing person: body, stance, aiming behaviour and gesture timing.

    Segment lengths left at ``None`` follow from ``height_m`` (Drillis & Contini anthropometry).
    """

    handedness: Hand = "right"
    dominant_eye: Hand | None = Field(default=None, description="None: same side as the hand")
    height_m: float = Field(default=1.75, gt=1.0, lt=2.3)
    shoulder_width_m: float | None = Field(default=None, description="joint centres; 0.20 H")
    upper_arm_m: float | None = Field(default=None, description="0.186 H")
    forearm_m: float | None = Field(default=None, description="0.146 H")
    hand_m: float | None = Field(default=None, description="wrist to index tip; 0.108 H")
    standing_position: Vec2 = Field(default=(0.40, 1.10), description="feet centre, workplane")
    facing_deg: float = Field(default=0.0, description="0 faces the camera (-y)")
    aim_model: Literal["eye_fingertip", "arm_ray"] = "eye_fingertip"
    eye_weight: float = Field(
        default=0.28,
        ge=0.0,
        le=1.0,
        description="eye_fingertip: aim line origin between shoulder (0) and dominant eye (1)",
    )
    elbow_bend_deg: float = Field(default=15.0, ge=0.0, lt=90.0, description="while pointing")
    elbow_outward: float = Field(
        default=0.5, ge=0.0, description="elbow swivel: outward per unit downward"
    )
    lean_deg: float = Field(default=4.0, ge=0.0, lt=45.0, description="forward lean pointing")
    fingertip_standoff_m: float = Field(
        default=0.05, ge=0.0, description="closest the fingertip comes to the target"
    )
    aim_sigma_m: float = Field(
        default=0.005, ge=0.0, description="per-gesture random aim error per axis, table"
    )
    non_dominant_bias_m: Vec2 = Field(
        default=(0.03, 0.033), description="other hand's constant offset: outward, away from body"
    )
    non_dominant_sigma_m: float = Field(default=0.005, ge=0.0, description="its extra random part")
    non_dominant_tremor_scale: float = Field(default=1.6, ge=0.0)
    tremor_m: float = Field(default=0.003, ge=0.0, description="physiological, at the fingertip")
    tremor_hz: Vec2 = Field(default=(8.0, 12.0), description="physiological band")
    drift_m: float = Field(default=0.006, ge=0.0, description="slow sway at the fingertip")
    drift_hz: float = Field(default=0.35, gt=0.0)
    raise_s: float = Field(default=0.8, gt=0.0)
    settle_tau_s: float = Field(default=0.12, gt=0.0)
    settle_s: float = Field(default=0.45, ge=0.0, description="length of the settling phase")
    settle_offset_m: float = Field(default=0.04, ge=0.0, description="fingertip miss at raise end")
    hold_s: float = Field(default=2.0, gt=0.0, description="when a step sets none")
    lower_s: float = Field(default=0.7, gt=0.0)
    pause_s: float = Field(default=1.0, ge=0.0, description="rest before each gesture")
    rest_elbow_flex_deg: float = Field(default=55.0, ge=0.0, lt=150.0)
    rest_upper_arm_back_deg: float = Field(default=6.0)
    shirt_color: Rgb = (48, 88, 150)
    trousers_color: Rgb = (52, 52, 60)
    skin_color: Rgb = (214, 170, 140)
    hair_color: Rgb = (60, 42, 30)

    def resolved_dominant_eye(self) -> Hand:
        """The sighting eye: people usually sight with the eye on their hand's side."""
        return self.dominant_eye if self.dominant_eye is not None else self.handedness


class NoiseConfig(Section):
    """RealSense-like sensor noise; banks are pre-generated so a frame costs no random draws."""

    depth_sigma_a_m: float = Field(default=0.0005, ge=0.0)
    depth_sigma_b_per_m: float = Field(default=0.0015, ge=0.0, description="sigma = a + b z^2")
    edge_threshold_m: float = Field(default=0.05, gt=0.0, description="jump that makes a hole")
    edge_hole_prob: float = Field(default=0.7, ge=0.0, le=1.0)
    dropout_rate: float = Field(default=0.002, ge=0.0, le=1.0)
    color_sigma: float = Field(default=2.0, ge=0.0, description="8-bit levels")
    bank_size: int = Field(default=12, ge=1, le=64)


class ScriptStep(Section):
    """One gesture: point at a target (board target name or object id) with a hand.

    ``say`` makes it a step of the scripted session: the operator speaks while pointing and the
    camera service publishes the words as a final transcript ``say_offset_s`` after the raise
    begins (default: when the arm arrives). ``expect`` is the selection a correct system makes
    (an object id or an area id; default the target itself).
    """

    target: str
    hand: HandChoice = "dominant"
    hold_s: float | None = Field(default=None, gt=0.0)
    say: str | None = None
    say_offset_s: float | None = Field(default=None, description="from the raise start")
    say_confidence: float = Field(default=0.92, ge=0.0, le=1.0)
    expect: str | None = None


def _default_script() -> list[ScriptStep]:
    names = [f"T{i}" for i in range(1, 11)]
    return [ScriptStep(target=n, hand="dominant") for n in names] + [
        ScriptStep(target=n, hand="non_dominant") for n in names
    ]


class ScriptConfig(Section):
    """What the operator does, in order; ``loop`` repeats it forever."""

    steps: list[ScriptStep] = Field(default_factory=_default_script)
    loop: bool = True


class BystanderConfig(Section):
    """A second person walking back and forth behind the operator (for tracking tests)."""

    enabled: bool = False
    height_m: float = Field(default=1.70, gt=1.0, lt=2.3)
    path_y_m: float = 1.5
    x_range: Vec2 = (-0.9, 1.7)
    speed_mps: float = Field(default=0.8, gt=0.0)
    shirt_color: Rgb = (150, 60, 50)
    trousers_color: Rgb = (70, 60, 45)


class DetectionsConfig(Section):
    """The simulated object detector: every object, with a little position noise, at a rate."""

    enabled: bool = True
    rate_hz: float = Field(default=5.0, gt=0.0)
    noise_m: float = Field(default=0.002, ge=0.0, description="sigma per axis, table plane")
    score: float = Field(default=0.95, ge=0.0, le=1.0)


class RobotConfig(Section):
    """The simulated robot: its base on the table and a tool tip that touches board markers.

    The base pose is the truth `deixis calibrate robot --source sim` is judged against. The
    default stands the base on the table top beside the board's right edge (x = 1.05 m, past
    markers 102/103 at x = 0.80 m), its x axis turned toward the board, so every corner marker
    lies within a UR10's 1.3 m reach.
    """

    base_position: Vec3 = Field(default=(1.05, 0.30, 0.0), description="workplane, m")
    base_rpy_deg: Vec3 = Field(
        default=(0.0, 0.0, 180.0),
        description="base axes in the workplane: roll, pitch, yaw about workplane x, y, z "
        "(R = Rz(yaw) Ry(pitch) Rx(roll))",
    )
    tcp_noise_m: float = Field(
        default=0.001, ge=0.0, description="per touch and axis: where the tip lands, robot frame"
    )
    tcp_jitter_m: float = Field(
        default=0.0001, ge=0.0, description="per sample and axis, while it holds still"
    )
    tcp_rate_hz: float = Field(default=50.0, gt=0.0, description="TcpPose publications per second")
    move_s: float = Field(default=0.4, gt=0.0, description="from one marker to the next")
    approach_m: float = Field(default=0.05, ge=0.0, description="lift between touches")


class SimConfig(Section):
    """The whole simulated cell. Image size and frame rate belong to the camera service."""

    seed: int = Field(default=0, ge=0, description="all randomness derives from it")
    camera: CameraConfig = Field(default_factory=CameraConfig)
    board: BoardConfig = Field(default_factory=BoardConfig)
    table: TableConfig = Field(default_factory=TableConfig)
    objects: list[ObjectConfig] = Field(default_factory=_default_objects)
    operator: OperatorConfig = Field(default_factory=OperatorConfig)
    noise: NoiseConfig = Field(default_factory=NoiseConfig)
    script: ScriptConfig = Field(default_factory=ScriptConfig)
    bystander: BystanderConfig = Field(default_factory=BystanderConfig)
    detections: DetectionsConfig = Field(default_factory=DetectionsConfig)
    robot: RobotConfig = Field(default_factory=RobotConfig)
    places: dict[str, Vec2] = Field(
        default_factory=dict,
        description="named aim points (workplane, not drawn): script targets that are neither "
        "board targets nor objects, e.g. the centres of the place protocol's areas",
    )

    @model_validator(mode="after")
    def _script_targets_exist(self) -> SimConfig:
        known = set(self.board.targets) | {o.id for o in self.objects} | set(self.places)
        unknown = sorted({s.target for s in self.script.steps} - known)
        if unknown:
            raise ValueError(f"script points at unknown targets {unknown}")
        ids = [o.id for o in self.objects]
        if len(ids) != len(set(ids)):
            raise ValueError("object ids must be unique")
        if set(ids) & set(self.board.targets):
            raise ValueError("object ids must differ from target names")
        clash = sorted(set(self.places) & (set(ids) | set(self.board.targets)))
        if clash:
            raise ValueError(f"place names {clash} must differ from target names and object ids")
        return self
