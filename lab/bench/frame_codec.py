"""The Frame hop's steps in one process: build, encode, to Zenoh, to_bytes, decode, per path.

Two paths run interleaved on the same 640x480 rgb8 + z16 frame, so a shared machine's load hits
both alike: `reference` is plain msgpack and pydantic (arrays copied by `tobytes`, dump, second
validation, `msgpack.packb`, `ZBytes(payload)`; `msgpack.unpackb` copies each bin, then
validation), and `deixis` is what the camera and the services run (`rgb_image`/`depth_image`
views, `schemas.codec`, the payload written into the node's shared memory). `to_zenoh` leaves
the put out: a cross-process put copies bytes once more, into the transport's shared memory
(Zenoh's transport optimization), and copies a shared-memory buffer not at all. `to_bytes` is
zenoh-python's copy out of the received sample, on both paths. Figures are microseconds, the
median (and 90th percentile) of `--runs` rounds after a warm-up.

Run as `python -m lab.bench.frame_codec [--runs N] [--json]`.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import msgpack
import numpy as np
import zenoh
from numpy.typing import NDArray

from schemas.camera import CameraInfo, DistortionModel, Frame, Image
from schemas.codec import decode, encode, encoding_of, packb
from schemas.jsonview import dumps
from services.runtime.images import color_array, depth_array, depth_image, rgb_image
from services.runtime.shm import ShmWriter

WIDTH, HEIGHT = 640, 480
STEPS = ("build", "encode", "to_zenoh", "to_bytes", "decode")
WARMUP_ROUNDS = 20


def _info() -> CameraInfo:
    return CameraInfo(
        camera_id="cam0",
        width=WIDTH,
        height=HEIGHT,
        fx=600.0,
        fy=600.0,
        ppx=320.0,
        ppy=240.0,
        model=DistortionModel.BROWN_CONRADY,
        coeffs=(0.1, -0.05, 0.001, 0.0, 0.0),
        depth_scale=0.001,
        fps=30.0,
        source="synthetic",
        stamp=time.time(),
    )


def _reference_build(
    info: CameraInfo, rgb: NDArray[np.uint8], depth: NDArray[np.uint16], seq: int
) -> Frame:
    color = Image(encoding="rgb8", width=WIDTH, height=HEIGHT, data=rgb.tobytes())
    z16 = Image(
        encoding="z16", width=WIDTH, height=HEIGHT, data=depth.astype("<u2", copy=False).tobytes()
    )
    return Frame(camera_id="cam0", seq=seq, stamp=time.time(), info=info, color=color, depth=z16)


def _reference_encode(frame: Frame) -> bytes:
    data = frame.model_dump(mode="python")
    Frame.model_validate(data)
    return packb(data)


def _reference_decode(payload: bytes) -> Frame:
    return Frame.model_validate(msgpack.unpackb(payload, raw=False, strict_map_key=True))


def _deixis_build(
    info: CameraInfo, rgb: NDArray[np.uint8], depth: NDArray[np.uint16], seq: int
) -> Frame:
    return Frame(
        camera_id="cam0",
        seq=seq,
        stamp=time.time(),
        info=info,
        color=rgb_image(rgb),
        depth=depth_image(depth),
    )


def _deixis_encode(frame: Frame) -> bytes:
    return encode(frame)[0]


def _deixis_decode(payload: bytes) -> Frame:
    return decode(payload, Frame, encoding_of(Frame))


_SHM = ShmWriter(True)


def _reference_to_zenoh(payload: bytes) -> zenoh.ZBytes:
    return zenoh.ZBytes(payload)


def _deixis_to_zenoh(payload: bytes) -> zenoh.ZBytes:
    """As `Publisher.put` does: a shared-memory buffer when it can, then no copy into ZBytes."""
    return zenoh.ZBytes(_SHM.payload(payload))


_Path = tuple[
    Callable[..., Frame],
    Callable[[Frame], bytes],
    Callable[[bytes], zenoh.ZBytes],
    Callable[[bytes], Frame],
]
PATHS: dict[str, _Path] = {
    "reference": (_reference_build, _reference_encode, _reference_to_zenoh, _reference_decode),
    "deixis": (_deixis_build, _deixis_encode, _deixis_to_zenoh, _deixis_decode),
}


def _round(
    path: str,
    info: CameraInfo,
    rgb: NDArray[np.uint8],
    depth: NDArray[np.uint16],
    seq: int,
    out: dict[str, list[float]],
) -> None:
    """One frame through every step, each timed; the arrays are read as pose would."""
    build, enc, to_zenoh, dec = PATHS[path]
    clock = time.perf_counter
    t0 = clock()
    frame = build(info, rgb, depth, seq)
    t1 = clock()
    payload = enc(frame)
    t2 = clock()
    zbytes = to_zenoh(payload)
    t3 = clock()
    received = zbytes.to_bytes()
    t4 = clock()
    decoded = dec(received)
    color, z = color_array(decoded.color), depth_array(decoded.depth)  # type: ignore[arg-type]
    t5 = clock()
    if color.shape != rgb.shape or z.shape != depth.shape:
        raise AssertionError("decoded arrays have the wrong shape")
    for step, seconds in zip(STEPS, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True):
        out[step].append(seconds * 1e6)


def _summary(values: Sequence[float]) -> dict[str, float]:
    ordered = sorted(values)
    return {
        "median": round(statistics.median(ordered), 1),
        "p90": round(ordered[int(0.9 * (len(ordered) - 1))], 1),
    }


def run(runs: int) -> dict[str, Any]:
    """Per path and step, the median and p90 in microseconds; payload sizes; equal bytes."""
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8)
    depth = rng.integers(0, 8000, (HEIGHT, WIDTH), dtype=np.uint16)
    info = _info()
    times: dict[str, dict[str, list[float]]] = {p: {s: [] for s in STEPS} for p in PATHS}
    scratch: dict[str, list[float]] = {s: [] for s in STEPS}
    for seq in range(WARMUP_ROUNDS):
        for path in PATHS:
            _round(path, info, rgb, depth, seq, scratch)
    for seq in range(runs):
        for path in PATHS if seq % 2 == 0 else reversed(PATHS):
            _round(path, info, rgb, depth, seq, times[path])
    frame = _deixis_build(info, rgb, depth, 0)
    same = _reference_encode(frame) == _deixis_encode(frame)
    report: dict[str, Any] = {
        "frame": f"{WIDTH}x{HEIGHT} rgb8 + z16",
        "shared_memory_puts": _SHM.written,
        "payload_bytes": len(_deixis_encode(frame)),
        "runs": runs,
        "same_bytes": same,
        "us": {},
    }
    for path, steps in times.items():
        totals = [sum(parts) for parts in zip(*steps.values(), strict=True)]
        report["us"][path] = {s: _summary(v) for s, v in steps.items()} | {
            "total": _summary(totals)
        }
    return report


def _table(report: dict[str, Any]) -> str:
    lines = [
        f"{report['frame']}, {report['payload_bytes']} bytes, {report['runs']} runs, "
        f"same bytes on both paths: {report['same_bytes']}",
        f"{'step (us, median / p90)':<24}" + "".join(f"{p:>20}" for p in PATHS),
    ]
    for step in (*STEPS, "total"):
        cells = "".join(
            f"{report['us'][p][step]['median']:>11.1f} / {report['us'][p][step]['p90']:<6.1f}"
            for p in PATHS
        )
        lines.append(f"{step:<24}{cells}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="frame_codec", description=__doc__)
    parser.add_argument("--runs", type=int, default=500, help="measured rounds per path")
    parser.add_argument("--json", action="store_true", help="one JSON line")
    args = parser.parse_args(argv)
    if args.runs < 1:
        print("frame_codec: --runs must be at least 1", file=sys.stderr)
        return 2
    report = run(args.runs)
    print(dumps(report) if args.json else _table(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
