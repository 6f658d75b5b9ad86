"""Images for a viewer: colour as JPEG, depth colourised then JPEG, a projection checked.

Pure (OpenCV and numpy): the service runs these on its worker thread, never on the loop, and
only for an image a viewer is subscribed to at `view.image_hz`.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from schemas.camera import Image
from services.runtime.images import ImageError, color_array, depth_array

JPEG_MAGIC = b"\xff\xd8"


def color_jpeg(image: Image, quality: int) -> bytes:
    """The colour image as JPEG bytes (a JPEG frame is passed on as it came)."""
    if image.encoding == "jpeg":
        return bytes(image.data)
    rgb = color_array(image)
    return encode_jpeg(np.ascontiguousarray(rgb[:, :, ::-1]), quality)


def colorize_depth(
    depth: NDArray[np.uint16], depth_scale: float, near_m: float, far_m: float
) -> NDArray[np.uint8]:
    """BGR (H, W, 3): near red through far blue (OpenCV's turbo map), no reading black."""
    metres = depth.astype(np.float32) * np.float32(depth_scale)
    scaled = np.clip((metres - near_m) / (far_m - near_m), 0.0, 1.0)
    levels = (255.0 - scaled * 255.0).astype(np.uint8)  # near -> 255 (red end of turbo)
    bgr = cv2.applyColorMap(levels, cv2.COLORMAP_TURBO)
    bgr[depth == 0] = 0
    return np.asarray(bgr, dtype=np.uint8)


def depth_jpeg(
    image: Image, depth_scale: float, near_m: float, far_m: float, quality: int
) -> bytes:
    return encode_jpeg(colorize_depth(depth_array(image), depth_scale, near_m, far_m), quality)


def encode_jpeg(bgr: NDArray[np.uint8], quality: int) -> bytes:
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ImageError("encode_failed", "OpenCV could not encode the JPEG")
    return buf.tobytes()


def check_jpeg(payload: bytes, encoding: str) -> str | None:
    """Why a projection payload is not a JPEG, or None when it is one."""
    if not encoding.startswith("image/jpeg"):
        return f"encoding {encoding!r} is not image/jpeg"
    if not payload.startswith(JPEG_MAGIC):
        return "payload does not start with the JPEG marker FF D8"
    return None
