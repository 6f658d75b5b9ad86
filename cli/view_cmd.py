"""`deixis view [--port 8765] [--host 127.0.0.1]`: the view service in the foreground.

The same service `deixis run view` starts for systemd and compose; the options override
`view.port` and `view.host` and are checked as the cell file's values are.
"""

from __future__ import annotations

import argparse

from pydantic import ValidationError

from cli.view_extra import missing_view
from settings import Settings, SettingsError
from settings.view import ViewSettings


def register(p: argparse.ArgumentParser) -> None:
    p.description = (
        "A Foxglove WebSocket server fed from Zenoh: transforms, the 3D scene (table, board, "
        "objects, camera, rays and pointed points, candidates), images and feedback. Open "
        "ws://HOST:PORT in Foxglove or Lichtblick."
    )
    p.add_argument("--port", type=int, default=None, help="TCP port (default view.port, 8765)")
    p.add_argument("--host", default=None, help="interface to bind (default view.host, 127.0.0.1)")


def log_name(_: argparse.Namespace) -> str:
    return "view"


def with_options(settings: Settings, args: argparse.Namespace) -> Settings:
    """The settings with --port and --host in `[view]`, validated like the cell file's."""
    changes = {k: v for k, v in (("port", args.port), ("host", args.host)) if v is not None}
    if not changes:
        return settings
    try:
        view = ViewSettings.model_validate({**settings.view.model_dump(), **changes})
    except ValidationError as exc:
        err = exc.errors()[0]
        raise SettingsError(f"--{err['loc'][0]}: {err['msg']}") from None
    return settings.model_copy(update={"view": view})


def run(settings: Settings, args: argparse.Namespace) -> int:
    if missing_view("deixis view"):
        return 2
    from services.registry import service_body, service_manifest
    from services.runtime.lifecycle import run as run_service

    return run_service(
        "view", with_options(settings, args), service_body("view"), service_manifest("view")
    )
