"""Runnable services by name: `deixis run NAME` and `deixis up` start them from here."""

from __future__ import annotations

import importlib

from services.runtime.lifecycle import Body
from services.runtime.manifest import Manifest

#: name -> module with an async `main(node)`.
SERVICES: dict[str, str] = {
    "camera": "services.camera.service",
    "pose": "services.pose.service",
    "pointer": "services.pointer.service",
    "snap": "services.snap.service",
    "orchestrator": "services.orchestrator.service",
    "ros2": "services.ros2.service",
    "view": "services.view.service",
}


def service_body(name: str) -> Body:
    if name not in SERVICES:
        raise KeyError(f"unknown service {name!r}: choose one of {', '.join(sorted(SERVICES))}")
    module = importlib.import_module(SERVICES[name])
    body: Body = module.main
    return body


def service_manifest(name: str) -> Manifest:
    """The keys `name` declares: `services/{name}/manifest.py`'s MANIFEST."""
    if name not in SERVICES:
        raise KeyError(f"unknown service {name!r}: choose one of {', '.join(sorted(SERVICES))}")
    manifest: Manifest = importlib.import_module(f"services.{name}.manifest").MANIFEST
    return manifest


def manifests() -> list[Manifest]:
    """Every service's manifest, in SERVICES order."""
    return [service_manifest(name) for name in SERVICES]
