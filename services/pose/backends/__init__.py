"""Pose backends by name: a new backend is one module (its class and its settings class) plus
one line in `BACKENDS`. Modules import onnxruntime only when a model is opened, so listing them
here costs nothing and `simulated` never loads it."""

from __future__ import annotations

from services.pose.backends.base import BackendError, PoseBackend
from services.pose.backends.blazepose import BlazePoseBackend
from services.pose.backends.movenet import MoveNetBackend
from services.pose.backends.rtmpose import RtmPoseBackend
from services.pose.backends.simulated import SimulatedBackend
from services.pose.backends.yolo_pose import YoloPoseBackend
from settings import Settings, SettingsError
from settings.plugins import registry

BACKENDS: dict[str, type[PoseBackend]] = registry(
    SimulatedBackend,
    MoveNetBackend,
    YoloPoseBackend,
    RtmPoseBackend,
    BlazePoseBackend,
)
NAMES = tuple(BACKENDS)


def check_pose_settings(settings: Settings) -> None:
    """The backend is known and every `[pose.<backend>]` table is valid (SettingsError if not)."""
    if settings.pose.backend not in BACKENDS:
        raise SettingsError(
            f"invalid settings:\n  pose.backend: unknown pose backend "
            f"{settings.pose.backend!r}: choose one of {', '.join(NAMES)}"
        )
    settings.pose.check_plugins(BACKENDS.values())


def make_backend(settings: Settings) -> PoseBackend:
    """Build the configured backend; BackendError says what is wrong with its model."""
    name = settings.pose.backend
    backend = BACKENDS.get(name)
    if backend is None:
        raise BackendError(f"unknown pose backend {name!r}: choose one of {', '.join(NAMES)}")
    settings.pose.check_plugins(BACKENDS.values())
    return backend.from_settings(settings)


__all__ = [
    "BACKENDS",
    "NAMES",
    "BackendError",
    "PoseBackend",
    "check_pose_settings",
    "make_backend",
]
