"""`deixis calibrate robot`: point pairs -> the robot base's pose in the workplane, stored and
published.

Pairs come typed (`--pair`), from a CSV (`--csv`), from the robot's TCP while a person touches
board markers with the tool tip (`--source tcp`), or from the simulated robot touching them
(`--source sim`, judged against `sim.robot`'s base pose). The fit (Kabsch, no scale) must leave
every pair within `calibrate.robot.max_residual_m` and the points must spread over the table.
The result goes to the robot-frame file (`--out`, else `robot.file`, else beside the workspace
file) and to `deixis/{cell}/robot/frame`, where running services take it.

Exit 0 on success; 1 when the fit is refused, no touch is recorded, no Zenoh peer answers for
the TCP sources, or the file cannot be written; 2 for unreadable pairs or settings.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from schemas import keys
from schemas.base import ROBOT_BASE_FRAME, Point3
from schemas.codec import DecodeError, decode
from schemas.jsonview import dumps
from schemas.robot import RobotFrame, RobotFrameSource, TcpPose
from services.calibrate.robot_pairs import (
    CSV_HEADER,
    PairError,
    Pairs,
    csv_pairs,
    touch_points,
    typed_pairs,
)
from services.calibrate.robot_touch import TouchError, collect_touches
from services.calibrate.truth import rotation_angle_deg
from services.geometry import GeometryError, RigidFit, RigidFitError, fit_checked
from services.runtime.node import Node
from services.runtime.session import unreachable, wait_linked
from services.sim.robot import SimTcp, base_pose
from services.workspace.robot_frame import RobotFrameModel, save_robot_frame
from settings import Settings
from settings.paths import default_file

DEFAULT_NAME = "robot.json"
PREFIX = "calibrate robot"
SOURCES: dict[str, RobotFrameSource] = {"typed": "typed", "csv": "csv", "tcp": "tcp", "sim": "sim"}


def robot_path(settings: Settings, out: str | None, cell_file: str | None) -> Path:
    """--out, else `robot.file`, else beside `workspace.file` (`X.workspace.json` ->
    `X.robot.json`), else beside the user's cell file or in the state directory."""
    if out or settings.robot.file:
        return Path(out or settings.robot.file or "")
    if settings.workspace.file:
        ws = Path(settings.workspace.file)
        stem = ws.name.removesuffix(".json").removesuffix(".workspace")
        return ws.with_name(f"{stem}.{DEFAULT_NAME}")
    return default_file(DEFAULT_NAME, cell_file, settings.cell)


def load_hint(settings: Settings, path: Path) -> str | None:
    if settings.robot.file and Path(settings.robot.file).resolve() == path.resolve():
        return None
    return f'the services load it at start once the cell file says robot.file = "{path}"'


def _say(text: str) -> None:
    print(f"{PREFIX}: {text}", file=sys.stderr, flush=True)


async def _sim_tcp(node: Node, tcp: SimTcp, rate_hz: float) -> None:
    """The simulated robot's driver: its tool tip on `robot/tcp`, at `rate_hz`."""
    pub = node.publisher(keys.robot_tcp(node.cell))
    while True:
        now = time.time()
        pub.put(
            TcpPose(
                position=Point3.of(ROBOT_BASE_FRAME, tcp.position(now)), source="sim", stamp=now
            )
        )
        await asyncio.sleep(1.0 / rate_hz)


async def _touched_pairs(node: Node, settings: Settings, sim: SimTcp | None) -> Pairs:
    opts = settings.calibrate.robot
    points = touch_points(settings.workspace.board, list(opts.markers))
    task: asyncio.Task[None] | None = None
    on_prompt = None
    if sim is not None:
        truth_points = touch_points(settings.sim.board, list(opts.markers))
        task = asyncio.create_task(_sim_tcp(node, sim, settings.sim.robot.tcp_rate_hz))

        def on_prompt(name: str, _: object) -> None:
            sim.touch(truth_points[name], time.time())

    try:
        touches = await collect_touches(
            node, points, opts.still_radius_m, opts.still_s, opts.timeout_s, on_prompt
        )
    finally:
        if task is not None:
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
    names = list(points)
    return Pairs(
        names,
        np.array([points[n] for n in names]),
        np.array([touches[n] for n in names]),
    )


async def _publish(node: Node, model: RobotFrameModel, confirm_s: float = 2.0) -> int:
    """Publish, then count the services that answer the queryable with this frame (until the
    count holds for two looks in a row, each service taking it in its own time)."""
    key = keys.robot_frame(node.cell)
    pub = node.publisher(key, block=True)
    pub.put(model.to_message())
    loop = asyncio.get_running_loop()
    deadline = loop.time() + confirm_s
    last = -1
    while True:
        await asyncio.sleep(0.2)
        accepted = 0
        for raw in await node.get(key, timeout_s=0.5, every_reply=True):
            try:
                got = RobotFrameModel.from_message(decode(raw.payload, RobotFrame, raw.encoding))
            except (DecodeError, GeometryError):
                continue
            accepted += got.same_as(model)
        if (accepted and accepted == last) or loop.time() >= deadline:
            return accepted
        last = accepted


def _truth(model: RobotFrameModel, settings: Settings) -> dict[str, float]:
    truth = base_pose(settings.sim.robot)
    return {
        "truth_error_m": float(np.linalg.norm(model.base.translation - truth[:3, 3])),
        "truth_error_deg": rotation_angle_deg(model.base.rotation, truth[:3, :3]),
    }


def _human(pairs: Pairs, residuals: np.ndarray, limit: float) -> list[str]:
    lines = [f"{PREFIX}: {len(pairs)} pairs (workplane -> robot base, m), residual of the fit"]
    for label, wp, rb, r in zip(pairs.labels, pairs.workplane, pairs.robot, residuals, strict=True):
        flag = "  OVER" if r > limit else ""
        lines.append(
            f"  {label:10s} ({wp[0]:+.4f}, {wp[1]:+.4f}, {wp[2]:+.4f}) -> "
            f"({rb[0]:+.4f}, {rb[1]:+.4f}, {rb[2]:+.4f})  {r * 1000:6.2f} mm{flag}"
        )
    return lines


def _summary(pairs: Pairs, fit: RigidFit | None, limit: float, source: str) -> dict[str, Any]:
    """The --json fields every outcome has: residual per pair (None without a fit)."""
    res = None if fit is None else fit.residuals_m
    return {
        "residual_m": None if res is None else dict(zip(pairs.labels, res.tolist(), strict=True)),
        "rms_m": None if fit is None else fit.rms_m,
        "max_residual_m": limit,
        "source": source,
    }


def _source(args: argparse.Namespace) -> RobotFrameSource | None:
    given = [s for s, on in (("typed", bool(args.pair)), ("csv", bool(args.csv))) if on]
    if args.source:
        given.append(args.source)
    if len(given) != 1:
        return None
    return SOURCES[given[0]]


async def calibrate_robot(settings: Settings, args: argparse.Namespace) -> int:
    opts = settings.calibrate.robot
    source = _source(args)
    if source is None:
        _say(
            "give the point pairs one way: --pair WX,WY,WZ=RX,RY,RZ (3 or more), --csv FILE "
            f"(header {','.join(CSV_HEADER)}), or --source tcp|sim"
        )
        return 2
    node = Node("calibrate", settings, announce=False)
    try:
        linked = await wait_linked(node.session)
        try:
            if source == "typed":
                pairs = typed_pairs(list(args.pair))
            elif source == "csv":
                pairs = csv_pairs(args.csv)
            else:
                touch_points(settings.workspace.board, list(opts.markers))  # refuse bad names
                if source == "tcp" and not linked:
                    _say(unreachable(settings.zenoh))
                    return 1
                sim = SimTcp(settings.sim) if source == "sim" else None
                pairs = await _touched_pairs(node, settings, sim)
        except PairError as exc:
            _say(str(exc))
            return 2
        except TouchError as exc:
            _say(str(exc))
            return 1
        report = sys.stderr if args.json else sys.stdout
        limit = opts.max_residual_m
        try:
            fit = fit_checked(
                pairs.workplane,
                pairs.robot,
                limit,
                opts.min_spread_m,
                ("workplane", "robot base"),
                pairs.labels,
            )
        except RigidFitError as exc:
            if exc.fit is not None:
                print("\n".join(_human(pairs, exc.fit.residuals_m, limit)), file=report)
            _say(f"refused: {exc}")
            if args.json:
                print(dumps({**_summary(pairs, exc.fit, limit, source), "refused": str(exc)}))
            return 1
        print("\n".join(_human(pairs, fit.residuals_m, limit)), file=report, flush=True)
        out = _summary(pairs, fit, limit, source)
        model = RobotFrameModel.from_fit(fit, pairs.labels, opts.max_residual_m, source)
        msg = model.to_message()
        out["frame"] = {"translation": list(msg.translation), "quaternion": list(msg.quaternion)}
        if source == "sim":
            out.update(_truth(model, settings))
        path = robot_path(settings, args.out, args.cell)
        calibration = {
            "method": source,
            "stamp": time.time(),
            "pairs": [
                {"label": lab, "workplane": wp.tolist(), "robot": rb.tolist(), "residual_m": r}
                for lab, wp, rb, r in zip(
                    pairs.labels,
                    pairs.workplane,
                    pairs.robot,
                    fit.residuals_m.tolist(),
                    strict=True,
                )
            ],
            **{k: v for k, v in out.items() if k.startswith("truth_")},
        }
        try:
            save_robot_frame(path, model, calibration)
        except OSError as exc:
            _say(
                f"cannot write the robot frame ({exc}): pass --out FILE in a writable "
                "directory, or set robot.file"
            )
            return 1
        out["file"] = str(path)
        accepted = await _publish(node, model) if linked else 0
        out["published"] = {"key": keys.robot_frame(settings.cell), "accepted_by": accepted}
        t = model.base.translation
        lines = [
            f"  robot base at ({t[0]:+.4f}, {t[1]:+.4f}, {t[2]:+.4f}) m in the workplane, "
            f"rms {fit.rms_m * 1000:.2f} mm",
        ]
        if "truth_error_m" in out:
            lines.append(
                f"  vs the simulated base: {out['truth_error_m'] * 1000:.2f} mm, "
                f"{out['truth_error_deg']:.3f} deg"
            )
        lines.append(f"  wrote {path}")
        hint = load_hint(settings, path)
        if hint:
            lines.append(f"  {hint}")
            out["hint"] = hint
        if linked:
            lines.append(
                f"  published on {out['published']['key']}: {accepted} running service(s) now "
                "use it"
            )
        else:
            lines.append(f"  not published: {unreachable(settings.zenoh)}")
        print("\n".join(lines), file=report, flush=True)
        if args.json:
            print(dumps(out), flush=True)
        return 0
    finally:
        await node.close()


def run_calibrate_robot(settings: Settings, args: argparse.Namespace) -> int:
    return asyncio.run(calibrate_robot(settings, args))
