"""One isolated local Zenoh network per test: a free loopback port and the settings that use it."""

from __future__ import annotations

import json
import os
import socket
from dataclasses import dataclass

from settings import Settings, load_settings

TEST_POSE_BACKEND = "simulated"
"""The demo cell runs BlazePose; the tests that need speed (and the sim's truth) run this one. A test
that means the real model says so with its own `pose.backend` override, which comes later and wins."""


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Net:
    """One isolated local Zenoh network: its hub endpoint and the env that points deixis at it."""

    port: int

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    @property
    def env(self) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if not k.startswith("DEIXIS_")}
        env["DEIXIS_ZENOH__HUB"] = self.endpoint
        env["DEIXIS_ZENOH__CONNECT"] = json.dumps([self.endpoint])
        env["DEIXIS_POSE__BACKEND"] = TEST_POSE_BACKEND
        env["PYTHONUNBUFFERED"] = "1"
        return env

    def overrides(self) -> list[str]:
        return [f"zenoh.hub={self.endpoint}", f'zenoh.connect=["{self.endpoint}"]']

    def settings(self, *extra: str) -> Settings:
        pose = f"pose.backend={TEST_POSE_BACKEND}"
        return load_settings(None, [pose, *self.overrides(), *extra], environ={})
