"""`deixis pose IMAGE`: one photo through a pose backend, as JSON and/or a skeleton drawing.

Exit codes: 0 done, 2 bad arguments or unreadable image, 3 unusable model (as the service).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from schemas.jsonview import dumps
from schemas.pose import LAYOUTS, Layout, Person2D
from services.pose.backends import NAMES, BackendError, make_backend
from services.pose.draw import draw_people
from settings import Settings
from settings.pose import PoseSettings


def read_rgb(path: str) -> NDArray[np.uint8]:
    """Any image OpenCV reads (greyscale too) as RGB (H, W, 3) uint8; ValueError if it cannot."""
    if not Path(path).is_file():
        raise ValueError(f"image {path} does not exist")
    bgr = cv2.imread(path, cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"image {path} is not an image OpenCV can read")
    return np.ascontiguousarray(bgr[:, :, ::-1])


def person_json(person: Person2D, layout: Layout = "coco17") -> dict[str, Any]:
    """The issue's shape: score, bbox [x0, y0, x1, y1], keypoints {name: [u, v, score]} in the
    layout's order."""
    b = person.bbox
    return {
        "score": round(person.score, 4),
        "bbox": [round(b.x0, 2), round(b.y0, 2), round(b.x1, 2), round(b.y1, 2)],
        "keypoints": {
            name: [round(kp.u, 2), round(kp.v, 2), round(kp.score, 4)]
            for name in LAYOUTS[layout]
            if (kp := person.keypoints.get(name)) is not None
        },
    }


def run_pose(settings: Settings, args: argparse.Namespace) -> int:
    pose = settings.pose
    # A cell on the simulated backend (tests) still reads photos with the shipped default model.
    shipped = str(PoseSettings.model_fields["backend"].default)
    backend_name = args.backend or (pose.backend if pose.backend != "simulated" else shipped)
    if backend_name == "simulated" or backend_name not in NAMES:
        choices = ", ".join(n for n in NAMES if n != "simulated")
        print(
            f"deixis pose: backend {backend_name!r} cannot read photos: choose one of {choices}",
            file=sys.stderr,
        )
        return 2
    update: dict[str, object] = {"backend": backend_name}
    if args.model:
        update["model"] = args.model
    settings = settings.model_copy(update={"pose": pose.model_copy(update=update)})
    try:
        rgb = read_rgb(args.image)
    except ValueError as exc:
        print(f"deixis pose: {exc}", file=sys.stderr)
        return 2
    try:
        backend = make_backend(settings)
        backend.infer(rgb)  # untimed: the first run at a new input size is slower
        backend.reset()  # a photo is a first frame: nothing tracked from the warm-up run
        t0 = time.perf_counter()
        people = backend.infer(rgb)
        ms = (time.perf_counter() - t0) * 1000.0
    except BackendError as exc:
        print(f"deixis pose: {exc}", file=sys.stderr)
        return 3
    if args.out:
        drawn = draw_people(rgb, people)
        try:
            written = cv2.imwrite(args.out, np.ascontiguousarray(drawn[:, :, ::-1]))
        except cv2.error:  # no writer for that file name's extension
            print(f"deixis pose: cannot write {args.out}: use a .png or .jpg name", file=sys.stderr)
            return 2
        if not written:
            print(f"deixis pose: cannot write {args.out}", file=sys.stderr)
            return 2
    report = {
        "people": [person_json(p, backend.layout) for p in people],
        "inference_ms": round(ms, 3),
        "backend": backend.name,
    }
    if args.json:
        print(dumps(report))
    else:
        noun = "person" if len(people) == 1 else "people"
        print(f"{args.image}: {len(people)} {noun}, {ms:.1f} ms ({backend.describe()})")
        for i, p in enumerate(people, 1):
            b = p.bbox
            arms = ", ".join(
                f"{n} ({kp.u:.0f}, {kp.v:.0f})"
                for n in ("left_shoulder", "right_shoulder", "left_wrist", "right_wrist")
                if (kp := p.keypoints.get(n)) is not None
            )
            print(
                f"  {i}: score {p.score:.2f}, box ({b.x0:.0f}, {b.y0:.0f})-({b.x1:.0f}, "
                f"{b.y1:.0f}); {arms or 'no arm keypoints'}"
            )
        if args.out:
            print(f"  drawn to {args.out}")
    return 0


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("image", help="photo (any format OpenCV reads)")
    p.add_argument(
        "--backend",
        default=None,
        help="the cell's pose.backend (default blazepose), movenet, yolo-pose, rtmpose",
    )
    p.add_argument(
        "--model", default=None, help="ONNX model file (default: the backend's bundled one)"
    )
    p.add_argument("--json", action="store_true", help="print people as JSON")
    p.add_argument("--out", default=None, metavar="VIS.png", help="draw the skeletons here")


run = run_pose
