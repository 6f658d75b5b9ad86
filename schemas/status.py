"""Service health: counters every service publishes once a second."""

from __future__ import annotations

from pydantic import Field

from schemas.base import Finite, Message


class ServiceStatus(Message):
    """Counters per key; `rejected` and `dropped` are the bad-input and overload evidence."""

    schema_name = "ServiceStatus"

    service: str
    instance: str
    stamp: Finite
    uptime_s: Finite = Field(ge=0)
    state: str = Field(default="running", description="starting, running, degraded, stopping")
    received: dict[str, int] = Field(default_factory=dict)
    rejected: dict[str, int] = Field(default_factory=dict, description="per key")
    rejected_reasons: dict[str, int] = Field(default_factory=dict, description="per reason kind")
    dropped: dict[str, int] = Field(default_factory=dict, description="per key, stale or overflow")
    published: dict[str, int] = Field(default_factory=dict)
    metrics: dict[str, Finite] = Field(default_factory=dict, description="fps, inference_ms, ...")
    detail: str = ""
    stale: dict[str, float] = Field(
        default_factory=dict,
        description="required input key -> seconds since its last sample, while degraded",
    )
