"""`deixis bench record`: recording the demo at 30 fps with colour and depth, does it keep up?

The demo cell (its services as processes around a hub here) runs at `camera.fps = 30`; once the
first frame arrived and a warm-up passed, `deixis record` runs as its own process (as under
`deixis up --record`) for the measured seconds. Reported: messages and MB/s written, the
recorder's own drops (its queue full), frames missing by seq in the file net of the frames the
camera itself skipped (its `skipped` metric over the same window: a camera behind the wall
clock skips seqs rather than slow the simulated world), the writer queue's depth at most and
each sample's lag from receive to written (median, p99), and the frame rate the file holds.
Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import psutil

from lab.bench.live import START_TIMEOUT_S, WARMUP_S, BenchFailed, bench_overrides
from schemas import keys
from schemas.camera import Frame
from schemas.codec import DecodeError, decode
from schemas.jsonview import dumps
from schemas.status import ServiceStatus
from services.launch import LocalCell, die_with_parent
from services.mcaplog.reader import RecordingError, read_samples
from services.recorder.child import READY_TEXT, record_command
from services.runtime.bridge import Policy
from services.runtime.node import Node
from settings import Settings, load_settings

FPS = 30.0
#: Time for the recorder to finish its file after the measured window.
FINISH_S = 120.0


def check_alive(cell: LocalCell) -> None:
    dead = {n: c.exit_code for n, c in cell.children.items() if c.exit_code is not None}
    if dead:
        raise BenchFailed(f"services exited during the run, exit codes {dead}")


def load_1m() -> float | None:
    try:
        return round(float(psutil.getloadavg()[0]), 2)
    except (OSError, AttributeError):
        return None


class CameraWatch:
    """The camera's latest status (its `skipped` frames) and whether a frame came yet."""

    def __init__(self) -> None:
        self.first_frame = asyncio.Event()
        self.skipped = 0.0

    async def frames(self, node: Node, key: str) -> None:
        async for _ in node.subscribe_raw(key, Policy.LATEST):
            self.first_frame.set()

    async def status(self, node: Node, key: str) -> None:
        async for item in node.subscribe(key, ServiceStatus, Policy.LATEST):
            self.skipped = item.msg.metrics.get("skipped", self.skipped)


def frame_seqs(path: Path, key: str) -> tuple[list[int], str | None]:
    """The seqs of the recorded frames on `key`, in file order (and a read error, if any)."""
    seqs: list[int] = []
    try:
        for sample in read_samples(path):
            if sample.key == key:
                try:
                    seqs.append(decode(sample.payload, Frame, sample.encoding).seq)
                except DecodeError:
                    continue
    except RecordingError as exc:
        return seqs, str(exc)
    return seqs, None


async def _record_bench(args: argparse.Namespace, path: Path) -> dict[str, Any]:
    overrides = [*bench_overrides(args), f"camera.fps={FPS:g}"]
    s: Settings = load_settings(args.cell, overrides)
    cell = LocalCell(s, args.cell, overrides, args.log_level, echo=False)
    cell.open_hub()
    node = Node("bench", s, announce=False)
    watch = CameraWatch()
    frame_key = keys.camera_frame(s.cell, s.camera.id)
    tasks = [
        asyncio.create_task(watch.frames(node, frame_key)),
        asyncio.create_task(watch.status(node, keys.status(s.cell, "camera"))),
    ]
    load_start = load_1m()
    recorder: asyncio.subprocess.Process | None = None
    try:
        await cell.start(list(s.services))
        try:
            await asyncio.wait_for(watch.first_frame.wait(), START_TIMEOUT_S)
        except TimeoutError:
            raise BenchFailed(f"no frame within {START_TIMEOUT_S:.0f} s of the start") from None
        await asyncio.sleep(WARMUP_S)
        check_alive(cell)
        recorder = await asyncio.create_subprocess_exec(
            *record_command(
                str(path), args.cell, overrides, args.log_level, ["--seconds", f"{args.seconds:g}"]
            ),
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
            stdin=asyncio.subprocess.DEVNULL,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
            start_new_session=True,
            preexec_fn=die_with_parent if sys.platform == "linux" else None,
        )
        assert recorder.stderr is not None and recorder.stdout is not None
        line = (await asyncio.wait_for(recorder.stderr.readline(), START_TIMEOUT_S)).decode()
        if not line.startswith(READY_TEXT):
            raise BenchFailed(f"the recorder did not start: {line.strip()}")
        skipped_start = watch.skipped
        started = time.monotonic()
        out, err = await asyncio.wait_for(recorder.communicate(), args.seconds + FINISH_S)
        finished_s = time.monotonic() - started
        skipped_end = watch.skipped
        check_alive(cell)
    finally:
        if recorder is not None and recorder.returncode is None:
            recorder.kill()
            await recorder.wait()
        await cell.stop()
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        await node.close()
        cell.close_hub()
    lines = [x for x in out.decode(errors="replace").splitlines() if x.strip()]
    if recorder.returncode != 0 or not lines:
        raise BenchFailed(f"the recorder failed ({recorder.returncode}): {err.decode()[-500:]}")
    summary: dict[str, Any] = json.loads(lines[-1])
    seqs, read_error = frame_seqs(path, frame_key)
    span = seqs[-1] - seqs[0] + 1 if seqs else 0
    camera_skipped = int(skipped_end - skipped_start)
    out_of_order = sum(1 for a, b in itertools.pairwise(seqs) if b <= a)
    return {
        "bench": "record",
        "seconds": args.seconds,
        "fps_asked": FPS,
        "pose_backend": s.pose.backend,
        "services": list(s.services),
        "file_bytes": path.stat().st_size,
        "recorder": {
            "messages": summary["messages"],
            "mb_per_s": summary["mb_per_s"],
            "payload_mb": summary["payload_mb"],
            "file_mb": summary["file_mb"],
            "dropped": summary["dropped"],
            "queue_max": summary["queue_max"],
            "queue_max_mb": summary["queue_max_mb"],
            "write_lag_ms": summary["write_lag_ms"],
            "finish_s": round(finished_s - args.seconds, 2),
        },
        "frames": {
            "recorded": len(seqs),
            "fps_recorded": round(len(seqs) / args.seconds, 2),
            "seq_span": span,
            "camera_skipped": camera_skipped,
            "missing_by_seq": max(0, span - len(seqs) - camera_skipped),
            "out_of_order": out_of_order,
            "read_error": read_error,
        },
        "dropped_samples": summary["dropped"] + max(0, span - len(seqs) - camera_skipped),
        "machine": {"cpus": os.cpu_count(), "load_1m_start": load_start, "load_1m_end": load_1m()},
        "exit_codes": {n: c.exit_code for n, c in cell.children.items()},
    }


def human(report: dict[str, Any]) -> str:
    r, f = report["recorder"], report["frames"]
    return "\n".join(
        [
            f"deixis bench record: {report['seconds']:g} s of the demo at {report['fps_asked']:g} fps "
            f"({', '.join(report['services'])}; pose {report['pose_backend']})",
            f"  recorder        {r['messages']} messages, {r['mb_per_s']:.1f} MB/s received, "
            f"{r['file_mb']:.1f} MB on disk, finished {r['finish_s']:.2f} s after the window",
            f"  dropped         {report['dropped_samples']} (recorder {r['dropped']}, "
            f"frames missing by seq {f['missing_by_seq']})",
            f"  writer queue    at most {r['queue_max']} samples ({r['queue_max_mb']:.1f} MB); "
            f"receive -> written median {r['write_lag_ms']['median']} ms, "
            f"p99 {r['write_lag_ms']['p99']} ms",
            f"  frames          {f['recorded']} recorded ({f['fps_recorded']:.1f} fps), "
            f"seq span {f['seq_span']}, camera skipped {f['camera_skipped']}",
            f"  machine         {report['machine']['cpus']} cpus, load "
            f"{report['machine']['load_1m_start']} -> {report['machine']['load_1m_end']}",
        ]
    )


def run_record_bench(settings: Settings, args: argparse.Namespace) -> int:
    del settings  # the bench builds its own, with camera.fps = 30
    with tempfile.TemporaryDirectory(prefix="deixis-bench-record-") as tmp:
        path = Path(args.out) if args.out else Path(tmp) / "bench.mcap"
        try:
            report = asyncio.run(_record_bench(args, path))
        except BenchFailed as exc:
            print(f"deixis bench record: {exc}", file=sys.stderr)
            return 1
    print(dumps(report) if args.json else human(report), flush=True)
    failed = {n: c for n, c in report["exit_codes"].items() if c != 0}
    return 1 if failed else 0
