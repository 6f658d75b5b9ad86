"""`[zenoh]`: how a process joins the Zenoh network."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from settings.base import Section

#: Default hub endpoint: `deixis up` listens here, every other session connects here.
DEFAULT_HUB = "tcp/127.0.0.1:7447"
#: What a frame may carry beyond its pixels (see `ZenohSettings.frame_limit`).
FRAME_HEADROOM_BYTES = 1 << 20


class ZenohSettings(Section):
    """How a service joins the Zenoh network.

    By default every session is a peer that connects to the local hub endpoint and listens on an
    ephemeral loopback port so peers can talk directly once the hub has introduced them.
    Multicast scouting is off by default: it sends datagrams beyond loopback.
    """

    mode: Literal["peer", "client", "router"] = "peer"
    connect: list[str] = Field(default_factory=lambda: [DEFAULT_HUB])
    listen: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:0"])
    hub: str = Field(default=DEFAULT_HUB, description="endpoint `deixis up` listens on")
    multicast_scouting: bool = False
    config_file: str | None = Field(default=None, description="a Zenoh JSON5 config; ZENOH_CONFIG")
    shared_memory: bool = True
    retry_initial_s: float = Field(
        default=0.5, gt=0, description="first wait after the router could not be reached"
    )
    retry_max_s: float = Field(default=8.0, gt=0, description="longest wait between attempts")
    tls_root_ca: str | None = Field(
        default=None,
        description="PEM file of the cell CA(s) that signed the peers' certificates (mutual TLS)",
    )
    tls_certificate: str | None = Field(
        default=None, description="this process's PEM certificate (`deixis certs`), CN = its name"
    )
    tls_private_key: str | None = Field(default=None, description="its PEM private key")

    @model_validator(mode="after")
    def _tls_complete(self) -> ZenohSettings:
        given = [self.tls_root_ca, self.tls_certificate, self.tls_private_key]
        if any(given) and not all(given):
            raise ValueError(
                "mutual TLS needs all three of zenoh.tls_root_ca, zenoh.tls_certificate and "
                "zenoh.tls_private_key (`deixis certs --out DIR` makes them)"
            )
        return self

    @property
    def tls(self) -> bool:
        """Whether this process authenticates with a certificate (mutual TLS)."""
        return self.tls_certificate is not None

    max_payload_bytes: int = Field(
        default=1 << 20,
        gt=0,
        description="largest payload of a message without images; bigger: dropped, too_large",
    )
    max_frame_bytes: int | None = Field(
        default=None,
        gt=0,
        description="largest payload carrying images; unset: camera.width x height x 5 + 1 MiB",
    )

    def frame_limit(self, width: int, height: int) -> int:
        """Bytes a frame may take: rgb8 colour (3 B/px) and z16 depth (2 B/px) at the camera's
        size, plus 1 MiB for the msgpack envelope and intrinsics (a few hundred bytes) and any
        larger colour encoding's slack, unless `max_frame_bytes` says otherwise."""
        if self.max_frame_bytes is not None:
            return self.max_frame_bytes
        return width * height * (3 + 2) + FRAME_HEADROOM_BYTES
