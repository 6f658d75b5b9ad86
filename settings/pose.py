"""`[pose]`: the backend and what every backend shares; each backend's own table
(`[pose.movenet]`, ...) is declared by the backend itself (see `settings.plugins`)."""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field

from settings.base import Section
from settings.plugins import PluginSection


class OnnxRuntimeSettings(Section):
    """How onnxruntime runs a model; providers are tried in order, unavailable ones skipped."""

    optimization: Literal["disable", "basic", "extended", "all"] = "all"
    providers: list[str] = Field(
        default_factory=lambda: ["cuda", "openvino", "cpu"],
        description="cuda, openvino, cpu or full onnxruntime provider names; cpu is always last",
    )
    inter_op_threads: int = Field(default=1, ge=1)
    # Off by default: on a cell PC the model shares the cores with the camera and the pointer, and
    # spinning threads starve them (2 cores, demo cell, BlazePose: inference median 114 ms with
    # spinning, 50 ms without). A machine with cores to spare may turn it on for a little latency.
    spin: bool = Field(
        default=False,
        description="idle intra-op threads spin (onnxruntime's own default); costs CPU on few cores",
    )


class TrackerSettings(Section):
    """Stable person ids across frames; every backend's output goes through it."""

    enabled: bool = True
    max_misses: int = Field(default=10, ge=0, description="frames a track survives unseen")
    min_iou: float = Field(default=0.2, ge=0, le=1)
    max_keypoint_distance: float = Field(
        default=0.5, gt=0, description="mean keypoint distance gate, in units of box size"
    )


class PoseSettings(PluginSection):
    section_name: ClassVar[str] = "pose"

    backend: str = Field(
        default="blazepose",
        description="a registered pose backend; simulated reads the sim's truth",
    )
    model: str | None = Field(default=None, description="ONNX file; movenet: the bundled one")
    threads: int = Field(default=0, ge=0, description="0 = number of cores")
    min_person_score: float = Field(default=0.2, ge=0, le=1)
    min_keypoint_score: float = Field(default=0.3, ge=0, le=1)
    onnx: OnnxRuntimeSettings = Field(default_factory=OnnxRuntimeSettings)
    tracker: TrackerSettings = Field(default_factory=TrackerSettings)
