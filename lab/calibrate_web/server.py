"""`deixis calibrate web`: an aiohttp page to click the table's corners on the live camera.

One asyncio loop runs the Zenoh node (the newest camera frame) and the web server. The page
is stateless towards the server: it sends all its clicks with every request, so a reload or a
second browser never confuses it. Routes:

* ``GET /``: the page; ``GET /static/...``: its script and style;
* ``GET /frame/color.jpg``, ``GET /frame/depth.jpg``: the newest frame (503 before one);
* ``GET /api/state``: camera, image size, frames received, where the file will go;
* ``POST /api/corners`` ``{"points": [[u, v], ...]}``: 3D corners, residual, warnings;
* ``POST /api/save`` ``{"points": [4 x [u, v]]}``: write the workspace file and publish it.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

from aiohttp import web

from lab.calibrate_web.clicks import ClickResult, evaluate_clicks
from lab.calibrate_web.frames import LatestFrame
from schemas import keys
from schemas.camera import Frame
from services.calibrate.publish import load_hint, publish_workspace, workspace_path
from services.runtime.bridge import Policy
from services.runtime.images import ImageError
from services.runtime.node import Node
from services.runtime.session import unreachable, wait_linked
from services.workspace.file import save_workspace
from settings import Settings

STATIC = Path(__file__).resolve().parent / "static"
NO_CACHE = {"Cache-Control": "no-store"}


class WebCalibrator:
    """The page's state on the server: the newest frame and where to save."""

    def __init__(self, node: Node, out: Path) -> None:
        self.node = node
        self.settings = node.settings
        self.out = out
        self.latest = LatestFrame()

    async def follow_frames(self) -> None:
        s = self.settings
        key = keys.camera_frame(s.cell, s.camera.id)
        async for item in self.node.subscribe(key, Frame, Policy.LATEST, maxsize=1):
            if item.msg.camera_id != s.camera.id:
                continue
            try:
                self.latest.update(item.msg)
            except (ImageError, ValueError) as exc:
                self.node.reject_kind(item.key, "bad_frame", str(exc))

    def evaluate(self, points: list[list[float]]) -> ClickResult:
        lf = self.latest
        if lf.depth is None or lf.intr is None or lf.frame is None:
            raise web.HTTPServiceUnavailable(text="no camera frame yet")
        return evaluate_clicks(
            points,
            lf.depth,
            lf.frame.info.depth_scale,
            lf.intr,
            self.settings.camera.id,
            self.settings.calibrate.web.depth_window,
        )

    # --- routes ---------------------------------------------------------------------------

    async def index(self, _: web.Request) -> web.FileResponse:
        return web.FileResponse(STATIC / "index.html", headers=NO_CACHE)

    async def frame_view(self, request: web.Request) -> web.Response:
        data = self.latest.view(request.match_info["which"])
        if data is None:
            raise web.HTTPServiceUnavailable(text="no camera frame yet")
        return web.Response(body=data, content_type="image/jpeg", headers=NO_CACHE)

    async def state(self, _: web.Request) -> web.Response:
        s, lf = self.settings, self.latest
        info = lf.frame.info if lf.frame is not None else None
        return web.json_response(
            {
                "cell": s.cell,
                "camera_id": s.camera.id,
                "frame_key": keys.camera_frame(s.cell, s.camera.id),
                "frames": lf.count,
                "width": info.width if info else None,
                "height": info.height if info else None,
                "age_s": time.monotonic() - lf.received if lf.count else None,
                "file": str(self.out),
            },
            headers=NO_CACHE,
        )

    async def corners(self, request: web.Request) -> web.Response:
        return web.json_response(self.evaluate(await _points(request)).as_json())

    async def save(self, request: web.Request) -> web.Response:
        points = await _points(request)
        result = self.evaluate(points)
        if result.workspace is None:
            reasons = "; ".join(result.warnings) or "click all four corners first"
            return web.json_response(
                {**result.as_json(), "error": f"not saved: {reasons}"}, status=400
            )
        calibration = {
            "method": "web",
            "stamp": time.time(),
            "clicks_px": points,
            "warnings": result.warnings,
            "frame_seq": self.latest.frame.seq if self.latest.frame else None,
        }
        try:
            save_workspace(self.out, result.workspace, calibration)
        except OSError as exc:
            error = f"not saved: cannot write {self.out} ({exc})"
            print(f"calibrate web: {error}: restart with --out FILE", file=sys.stderr, flush=True)
            return web.json_response({**result.as_json(), "error": error}, status=500)
        accepted = await publish_workspace(self.node, result.workspace)
        hint = load_hint(self.settings, self.out)
        print(
            f"calibrate web: wrote {self.out}; published on "
            f"{keys.workspace(self.settings.cell)} ({accepted} running service(s) use it)"
            + (f"; {hint}" if hint else ""),
            flush=True,
        )
        return web.json_response(
            {**result.as_json(), "saved": str(self.out), "accepted_by": accepted}
        )

    def app(self) -> web.Application:
        app = web.Application(client_max_size=64 * 1024)
        app.router.add_get("/", self.index)
        app.router.add_get("/frame/{which:color|depth}.jpg", self.frame_view)
        app.router.add_get("/api/state", self.state)
        app.router.add_post("/api/corners", self.corners)
        app.router.add_post("/api/save", self.save)
        app.router.add_static("/static", STATIC, append_version=False)
        return app


async def _points(request: web.Request) -> list[list[float]]:
    """The request's clicks, validated: a list of up to four finite [u, v] pairs."""
    try:
        body: Any = await request.json()
    except json.JSONDecodeError as exc:
        raise web.HTTPBadRequest(text=f"body is not JSON: {exc}") from exc
    points = body.get("points") if isinstance(body, dict) else None
    if not isinstance(points, list) or len(points) > 4:
        raise web.HTTPBadRequest(text="expected {'points': [[u, v], ...]} with at most 4 points")
    out = []
    for p in points:
        if (
            not isinstance(p, list)
            or len(p) != 2
            or not all(isinstance(c, int | float) and abs(c) < 1e6 for c in p)
        ):
            raise web.HTTPBadRequest(text=f"a point must be [u, v] numbers, got {p!r}")
        out.append([float(p[0]), float(p[1])])
    return out


async def calibrate_web(settings: Settings, args: argparse.Namespace) -> int:
    opts = settings.calibrate.web
    host = args.host or opts.host
    port = opts.port if args.port is None else args.port
    node = Node("calibrate-web", settings, announce=False)
    cal = WebCalibrator(node, workspace_path(settings, args.out, args.cell))
    follower = asyncio.create_task(cal.follow_frames())
    runner = web.AppRunner(cal.app(), access_log=None, shutdown_timeout=1.0)
    await runner.setup()
    try:
        site = web.TCPSite(runner, host, port)
        try:
            await site.start()
        except OSError as exc:
            print(f"calibrate web: cannot listen on {host}:{port}: {exc}", file=sys.stderr)
            return 1
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        bound = runner.addresses[0][1] if runner.addresses else port
        print(f"calibrate web: open http://{host}:{bound}/ (Ctrl-C stops)", flush=True)
        print(f"calibrate web: Save writes {cal.out}", file=sys.stderr, flush=True)
        if not await wait_linked(node.session):
            # The page waits for the camera's frames; a router may still come up.
            print(
                f"calibrate web: {unreachable(settings.zenoh)}; the page shows the camera "
                "once it is reachable",
                file=sys.stderr,
                flush=True,
            )
        await stop.wait()
        return 0
    finally:
        follower.cancel()
        await asyncio.gather(follower, return_exceptions=True)
        await runner.cleanup()
        await node.close()


def run_calibrate_web(settings: Settings, args: argparse.Namespace) -> int:
    return asyncio.run(calibrate_web(settings, args))
