"""The pose backend interface: an RGB image (and, for the simulation only, its truth) in,
persons out."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from schemas.pose import Layout, Person2D
from schemas.sim import SimTruth
from settings import Settings
from settings.base import Section


class BackendError(Exception):
    """A backend that cannot start (missing or unusable model); the message names the file."""


class PoseBackend(ABC):
    """One pose estimator. `infer` is blocking and may run on a worker thread."""

    name: ClassVar[str]
    #: Its own `[pose.<name>]` table, declared beside the backend (None: it has none).
    settings_class: ClassVar[type[Section] | None] = None
    #: The keypoint names it produces (schemas.pose.LAYOUTS).
    layout: ClassVar[Layout] = "coco17"
    #: The simulated backend reads the truth of the frame instead of the pixels.
    needs_truth: ClassVar[bool] = False

    @classmethod
    def from_settings(cls, settings: Settings) -> PoseBackend:
        """Build from the whole cell (the simulated backend also needs the sim's seed)."""
        return cls(settings.pose)  # type: ignore[call-arg]

    @abstractmethod
    def infer(self, image: NDArray[np.uint8], truth: SimTruth | None = None) -> list[Person2D]:
        """Persons in `image` (H, W, 3 RGB), keypoints in its pixels, missing keypoints absent."""

    def reset(self) -> None:
        """Forget what carries over between frames (a tracking backend's regions): the next
        image is unrelated to the last, such as another photo. Stateless backends: nothing."""
        return None

    def describe(self) -> str:
        """One line for the log: model file, provider, threads."""
        return self.name

    def input_size(self, width: int, height: int) -> tuple[int, int] | None:
        """(h, w) of the model input for a width x height frame; None without a model."""
        return None
