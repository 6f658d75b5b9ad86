"""`python -m lab.view.screenshot --out FILE.png`: a picture of what `deixis view` serves.

Runs the demo cell (simulated pose, so it is quick) with the view, connects as a Foxglove
client, and takes the first SceneUpdate in which a hand points at the table (better: while a
selection is highlighted), with the colour image and the projection of the same moment. It
draws the decoded entities themselves: every line, sphere, cube, triangle and label the server
sent, in the frames the server's /tf relates, so the picture is the wire content, not a
re-rendering of deixis's own state.
"""

from __future__ import annotations

import argparse
import asyncio
import io
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # type: ignore[import-untyped]

from lab.view.bench import _stop_child, free_port
from lab.view.client import FoxgloveClient
from services.geometry import quat_to_matrix
from services.launch import LocalCell
from services.view.channels import topics
from settings import load_settings

SERVICES = ["camera", "pose", "pointer", "snap", "orchestrator", "view"]


async def capture(seconds: float, cell_file: str | None, extra: list[str]) -> dict[str, Any]:
    port = free_port()
    overrides = ["pose.backend=simulated", f"view.port={port}", *extra]
    s = load_settings(cell_file, overrides)
    cell = LocalCell(s, cell_file, overrides, echo=False)
    cell.open_hub()
    t = topics(s.camera.id)
    got: dict[str, Any] = {}
    try:
        await cell.start(SERVICES)
        client = await _connect(f"ws://127.0.0.1:{port}", 90)
        try:
            if not await client.wait_for(t.values(), 60):
                raise SystemExit("the view did not advertise its topics")
            await client.subscribe([t["scene"], t["color"], t["projection"], t["tf"]])
            await _collect(client, t, got, seconds)
        finally:
            await client.__aexit__()
        await _stop_child(cell, "view")
    finally:
        await cell.stop()
        cell.close_hub()
    if "scene" not in got:
        raise SystemExit("no scene with a pointing hand arrived: nothing to draw")
    return got


async def _connect(url: str, timeout_s: float) -> FoxgloveClient:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return await FoxgloveClient(url).__aenter__()
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.3)


def _score(update: Any) -> int:
    """0: no table or no pointing hand; more for a candidate, most for a winner on show."""
    ids = {e.id: e for e in update.entities}
    if "table" not in ids or not any(i.startswith("hand/") and e.spheres for i, e in ids.items()):
        return 0
    states = {kv.value for e in update.entities for kv in e.metadata if kv.key == "state"}
    return 1 + ("candidate" in states) + 2 * ("winner" in states)


async def _collect(
    client: FoxgloveClient, t: dict[str, str], got: dict[str, Any], seconds: float
) -> None:
    """The best-scoring scene within `seconds`, with the images and /tf of its moment."""
    dec = {name: client.decoder(topic) for name, topic in t.items() if topic in client.channels}
    by_topic = {topic: name for name, topic in t.items()}
    latest: dict[str, Any] = {}
    best = 0
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and best < 4:
        m = await client.next_message(1.0)
        if m is None:
            continue
        name = by_topic[m.topic]
        msg = dec[name].decode(m.payload)
        if name != "scene":
            latest[name] = msg
            continue
        score = _score(msg)
        if score > best and {"color", "tf"} <= set(latest):
            best, got["scene"], got["frames"] = score, msg, dict(latest)


def _to_workplane(tf: Any) -> Any:
    q = tf.rotation
    rot = quat_to_matrix(np.array([q.x, q.y, q.z, q.w]))
    origin = np.array([tf.translation.x, tf.translation.y, tf.translation.z])

    def convert(frame: str, pts: np.ndarray) -> np.ndarray:
        if frame == tf.parent_frame_id:  # camera -> workplane
            result: np.ndarray = (pts - origin) @ rot
            return result
        return pts

    return convert


def _rgba(c: Any) -> tuple[float, float, float, float]:
    return (c.r, c.g, c.b, max(c.a, 0.15))


def draw(got: dict[str, Any], out: Path) -> None:
    frames = got["frames"]
    convert = _to_workplane(frames["tf"].transforms[0])
    fig = plt.figure(figsize=(15, 6.2), facecolor="#20242a")
    # The 3D scene takes the left 62 %, beyond mplot3d's own margins; the images stack right.
    # mpl_toolkits is untyped: the 3D axes are Any to mypy.
    ax: Any = fig.add_axes((-0.02, 0.02, 0.66, 0.96), projection="3d", facecolor="#20242a")
    for e in got["scene"].entities:
        for line in e.lines:
            pts = convert(e.frame_id, np.array([[p.x, p.y, p.z] for p in line.points]))
            if line.type == 1:  # LINE_LOOP
                pts = np.vstack([pts, pts[:1]])
            ax.plot(
                pts[:, 0],
                pts[:, 1],
                pts[:, 2],
                color=_rgba(line.color),
                lw=max(0.8, line.thickness * 250),
            )
        for tri in e.triangles:
            pts = convert(e.frame_id, np.array([[p.x, p.y, p.z] for p in tri.points]))
            polys = [pts[k : k + 3] for k in range(0, len(pts), 3)]
            ax.add_collection3d(Poly3DCollection(polys, color=_rgba(tri.color), linewidths=0))
        for sph in e.spheres:
            p = convert(
                e.frame_id,
                np.array([[sph.pose.position.x, sph.pose.position.y, sph.pose.position.z]]),
            )
            ax.scatter(
                p[:, 0],
                p[:, 1],
                p[:, 2],
                s=(sph.size.x * 900) ** 2 / 20,
                color=_rgba(sph.color),
                depthshade=False,
            )
        for cube in e.cubes:
            c = convert(
                e.frame_id,
                np.array([[cube.pose.position.x, cube.pose.position.y, cube.pose.position.z]]),
            )[0]
            h = cube.size.x / 2
            sq = np.array([[-h, -h, 0], [-h, h, 0], [h, h, 0], [h, -h, 0]]) + c
            ax.add_collection3d(Poly3DCollection([sq], color=_rgba(cube.color)))
        for text in e.texts:
            p = convert(
                e.frame_id,
                np.array([[text.pose.position.x, text.pose.position.y, text.pose.position.z]]),
            )[0]
            ax.text(p[0], p[1], p[2], text.text, color=_rgba(text.color), fontsize=7)
    ax.set_xlim(-0.3, 1.1)
    ax.set_ylim(-0.3, 1.5)
    ax.set_zlim(-0.15, 1.45)
    ax.set_box_aspect((1.4, 1.8, 1.6), zoom=1.15)
    ax.view_init(elev=28, azim=-115)
    ax.set_axis_off()
    fig.text(0.02, 0.95, "/scene in the workplane frame (via /tf)", color="white", fontsize=11)
    for k, name in enumerate(("color", "projection")):
        img = frames.get(name)
        sub = fig.add_axes((0.655, 0.515 - k * 0.49, 0.335, 0.435))
        sub.set_axis_off()
        if img is not None:
            sub.imshow(plt.imread(io.BytesIO(img.data), format="jpeg"))
        sub.set_title(topics("cam0")[name], color="white", fontsize=9)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, facecolor=fig.get_facecolor())
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--seconds", type=float, default=40.0, help="longest wait for a good scene")
    p.add_argument("--cell", default=None)
    p.add_argument("--set", dest="overrides", action="append", default=[])
    args = p.parse_args()
    got = asyncio.run(capture(args.seconds, args.cell, args.overrides))
    draw(got, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
