"""`[pointer]`: the pointing algorithms, depth sampling, smoothing and the projection stream."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from schemas.pointer import RayModel
from settings.base import BOTH_HANDS, Hand, PointerMode, Section


class OneEuroSettings(Section):
    min_cutoff_hz: float = Field(default=1.0, gt=0)
    beta: float = Field(default=0.5, ge=0)
    d_cutoff_hz: float = Field(default=1.0, gt=0)


def _default_modes() -> list[PointerMode]:
    return ["deixis"]


class ReferencePointerSettings(Section):
    """The reference mode's own knobs, defaulting to the published tool's values."""

    min_keypoint_score: float = Field(
        default=0.8, ge=0, le=1, description="the reference ROS 2 node's confidence threshold"
    )
    window: int = Field(default=5, ge=1, description="moving-average length")
    max_misses: int = Field(default=10, ge=0, description="misses before the average resets")


#: The joint centres' depth behind the visible surface by anthropometry (m), for a pose source
#: whose keypoints are joint centres (`--set pointer.joint_depth_m.shoulder=0.04` ...).
ANTHROPOMETRIC_JOINT_DEPTH_M = {"shoulder": 0.04, "elbow": 0.035, "wrist": 0.025}


class JointDepth(Section):
    """deixis mode: how far a joint centre lies behind the surface the depth camera sees.

    Anthropometry puts the glenohumeral centre about 4 cm under the front of the shoulder, the
    wrist's about 2.5 cm and the elbow's about 3.5 cm deep (`ANTHROPOMETRIC_JOINT_DEPTH_M`). With
    the sim's true joints as keypoints that push back is what makes deixis beat the reference;
    with BlazePose in the loop it makes deixis lose: on the tuning sweep (seed 101, 6 scenarios)
    the same frames' shoulder->wrist ray misses by a median 7.2 cm pushed back and 5.8 cm through
    the seen surface (dominant hand; 7.0 / 7.1 non-dominant). The model's keypoints are not the
    joint centres, so the default is off (0); set these for a pose source that gives centres.
    """

    shoulder: float = Field(default=0.0, ge=0, le=0.15)
    elbow: float = Field(default=0.0, ge=0, le=0.12)
    wrist: float = Field(default=0.0, ge=0, le=0.1)

    def as_map(self) -> dict[str, float]:
        return {"shoulder": self.shoulder, "elbow": self.elbow, "wrist": self.wrist}


ConfirmSource = Literal["grasp", "speech", "evaluation"]


def _all_sources() -> list[ConfirmSource]:
    return ["grasp", "speech", "evaluation"]


class OnlineCorrectionSettings(Section):
    """deixis mode: a per-hand table correction learned from confirmed selections while the
    cell runs (services/pointer/online.py). Off by default: the reference comparison measures
    the pointer as it is."""

    enabled: bool = Field(default=False, description="learn from PointingConfirmation messages")
    sources: list[ConfirmSource] = Field(
        default_factory=_all_sources,
        min_length=1,
        description="confirmations learned from: grasp (a commanded pick), speech (a yes), "
        "evaluation (ground truth)",
    )
    forgetting: float = Field(
        default=0.95,
        gt=0.0,
        le=1.0,
        description="weight an older pair keeps per new one (1: never forget; 0.95: about the "
        "last 20 pairs count)",
    )
    ridge_m2: float = Field(
        default=1e-3, ge=0.0, description="pull of the linear part toward the identity, m^2"
    )
    min_affine_pairs: int = Field(
        default=6, ge=3, description="pairs since the reset before the map may scale or turn"
    )
    max_offset_m: float = Field(
        default=0.10, gt=0.0, description="largest shift the correction may apply"
    )
    max_scale: float = Field(
        default=0.15, ge=0.0, lt=1.0, description="the linear part's stretch or squash, at most"
    )
    max_rotation_deg: float = Field(
        default=10.0, ge=0.0, le=45.0, description="the linear part's turn, at most"
    )
    local_bandwidth_m: float = Field(
        default=0.03,
        ge=0.0,
        description="the local term's Gaussian bandwidth over the table (0: the affine map "
        "only); 3 cm, chosen on the tuning sweep (lab/replay_online.py)",
    )
    local_prior: float = Field(
        default=0.25,
        gt=0.0,
        description="pseudo-pairs of no residual the local term is shrunk by",
    )
    max_local_m: float = Field(
        default=0.10, gt=0.0, description="largest shift the local term may add"
    )
    reset_on_new_operator: bool = Field(
        default=True,
        description="forget when a new person becomes the operator (a new track that is not "
        "the operator found again, see same_operator_m and same_operator_gap_s)",
    )
    same_operator_m: float = Field(
        default=0.4,
        ge=0.0,
        description="a new pose track within this distance (shoulders' centre, m) of where the "
        "operator was last seen is the operator found again, not a new person",
    )
    same_operator_gap_s: float = Field(
        default=5.0,
        ge=0.0,
        description="... if it appears within this many seconds of the operator's last sighting",
    )

    @field_validator("sources")
    @classmethod
    def _sources_unique(cls, value: list[ConfirmSource]) -> list[ConfirmSource]:
        if len(set(value)) != len(value):
            raise ValueError(f"pointer.online_correction.sources lists a source twice: {value}")
        return value


class KeypointSigma(Section):
    """deixis mode: a keypoint's pixel error per axis (px) at score 1; it grows as 1 / score.

    From the measured BlazePose error against the rendered truth on the simulated cell (`deixis
    evaluate pose --backend blazepose`): median radial error shoulder 6.0, elbow 6.5, wrist 3.8
    px. For a round 2D Gaussian the median radius is 1.177 sigma, hence 5.1, 5.5, 3.2 px per
    axis. The index knuckle and the eye were not measured against their own truth: they take the
    wrist's value (small, sharp landmarks). `eyes` is the midpoint of both eyes (each with
    the eye's sigma, so 1/sqrt(2) of it); `fingertip` is found in the depth image
    (services/pointer/fingertip.py), a median 0.8 cm from the rendered tip on the tuning
    sweep, about 2 px at 1.8 m.
    """

    shoulder: float = Field(default=5.1, ge=0, le=100)
    elbow: float = Field(default=5.5, ge=0, le=100)
    wrist: float = Field(default=3.2, ge=0, le=100)
    index: float = Field(default=3.2, ge=0, le=100)
    eye: float = Field(default=3.2, ge=0, le=100)
    eyes: float = Field(default=2.3, ge=0, le=100)
    fingertip: float = Field(default=2.0, ge=0, le=100)

    def as_map(self) -> dict[str, float]:
        return {
            "shoulder": self.shoulder,
            "elbow": self.elbow,
            "wrist": self.wrist,
            "index": self.index,
            "eye": self.eye,
            "eyes": self.eyes,
            "fingertip": self.fingertip,
        }


class UncertaintySettings(Section):
    """deixis mode: the table covariance of each point (services/pointer/uncertainty.py).

    Noise part: keypoint pixel noise, depth noise at the joint's range and the joint-centre
    depth, propagated through deprojection, the ray and the plane (per frame, over the window's
    n hits), plus the measured spread of the window's raw hits over n. Then `bias_sigma_m`^2 I.
    """

    keypoint_sigma_px: KeypointSigma = Field(default_factory=KeypointSigma)
    depth_subpixel: float = Field(
        default=0.08,
        ge=0,
        le=1,
        description="stereo subpixel (disparity) RMS: D415 RMS depth error sigma_z = z^2 * "
        "subpixel / (fx * baseline); Intel's guide quotes 0.08 for a well-textured scene",
    )
    baseline_m: float = Field(default=0.055, gt=0, le=1, description="stereo baseline, D415: 55 mm")
    joint_depth_sigma_m: float = Field(
        default=0.01,
        ge=0,
        le=0.1,
        description="how uncertain the push back of each joint centre (joint_depth_m) is: "
        "anthropometry varies by about a centimetre between people and clothes",
    )
    # From the tuning sweep (seed 101, 12 scenarios, BlazePose, the default ray sight_fingertip):
    # a median per-scenario mean radial error of 2.61 cm on the dominant hand; for a 2D Gaussian
    # the mean radius is sigma * sqrt(pi / 2), so sigma = 2.1 cm. (shoulder_wrist through the
    # seen surface: 5.84 cm there, sigma 4.7 cm; set it with that ray.)
    bias_sigma_m: float = Field(
        default=0.021,
        ge=0,
        le=1,
        description="the pointing model's systematic error (isotropic sigma, m, on the table): "
        "it does not average away over frames",
    )


class PointerSettings(Section):
    modes: list[PointerMode] = Field(
        default_factory=_default_modes,
        min_length=1,
        description="algorithms run on every frame; the first is published on the plain hand key",
    )
    reference: ReferencePointerSettings = Field(default_factory=ReferencePointerSettings)
    correction_file: str | None = Field(
        default=None,
        description="deixis mode: per-hand table correction from `deixis evaluate accuracy "
        "--fit-correction FILE`; None: points as measured",
    )
    online_correction: OnlineCorrectionSettings = Field(default_factory=OnlineCorrectionSettings)
    hands: list[Hand] = Field(default_factory=lambda: list(BOTH_HANDS))
    operator: Literal["nearest", "track"] = "nearest"
    track_id: int | None = None
    min_keypoint_score: float = Field(default=0.3, ge=0, le=1)
    depth_window: int = Field(default=5, ge=1, le=31, description="odd window for median depth")
    joint_depth_m: JointDepth = Field(default_factory=JointDepth)
    ray: RayModel = Field(
        default="sight_fingertip",
        description="deixis mode's pointing ray (services/pointer/rays.py): shoulder_wrist, "
        "elbow_wrist, shoulder_index, eye_index, blend, shoulder_fingertip, eye_fingertip, "
        "sight_fingertip (the default: from between shoulder and eyes through the fingertip the "
        "depth image shows); a "
        "hand without the ray's joints has no point (no other ray stands in)",
    )
    measure_every_ray: bool = Field(
        default=False,
        description="deixis mode: find the eyes' midpoint and the fingertip on every frame even "
        "when `ray` does not run through them, and publish them, so `deixis evaluate accuracy` "
        "can score every ray on the same frames (it sets this); the fingertip search costs a few "
        "milliseconds a frame",
    )
    uncertainty: UncertaintySettings = Field(default_factory=UncertaintySettings)
    filter: Literal["moving_average", "one_euro", "none"] = "moving_average"
    window: int = Field(default=5, ge=1, description="moving-average length, as the reference")
    max_misses: int = Field(default=10, ge=0, description="misses before a hand's filter resets")
    one_euro: OneEuroSettings = Field(default_factory=OneEuroSettings)
    frame_ring: int = Field(default=30, ge=1, description="recent frames kept to pair People2D")
    projection_fps: float = Field(default=5.0, ge=0, description="0 disables the JPEG stream")
    projection_quality: int = Field(default=80, ge=10, le=100)
    max_wrist_below_plane_m: float = Field(
        default=0.05,
        ge=0,
        description="deixis mode: a hit is refused when the ray's far joint (the wrist, or the "
        "index knuckle) lies more than this below the table plane",
    )

    @field_validator("modes")
    @classmethod
    def _modes_unique(cls, value: list[PointerMode]) -> list[PointerMode]:
        if len(set(value)) != len(value):
            raise ValueError(f"pointer.modes lists a mode twice: {value}")
        return value
