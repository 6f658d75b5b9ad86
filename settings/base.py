"""The one strict base every cell-file section derives from, and the names sections share."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict

from schemas.base import BOTH_HANDS, Hand

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Rgb = tuple[int, int, int]
#: A hand as a protocol names it: by role (the operator's dominant one) or by side.
HandChoice = Literal["dominant", "non_dominant", "left", "right"]
PointerMode = Literal["deixis", "reference"]

__all__ = ["BOTH_HANDS", "Hand", "HandChoice", "PointerMode", "Rgb", "Section", "SettingsError"]


class SettingsError(ValueError):
    """Settings that cannot be used; the message says which field and what to fix."""


class Section(BaseModel):
    """Strict and immutable: a typo in a cell file is an error, not a silently ignored key, and a
    section handed to a service cannot change under it (derive a new one with `model_copy`)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def multiple_of_32(value: int) -> int:
    """Validator for model input sizes: the graphs fail on sides that are not multiples of 32."""
    if value % 32:
        raise ValueError(f"{value} is not a multiple of 32")
    return value
